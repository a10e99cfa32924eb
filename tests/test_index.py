"""The session index that dvc.yaml expands into per-session stages."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml

from motiontrans.errors import SessionError
from motiontrans.index import load_index, write_index
from tests.ingest import factories as f


def test_index_groups_sessions_and_is_canonical(tmp_path: Path) -> None:
    raw = tmp_path / "data" / "raw"
    raw.mkdir(parents=True)
    f.write_robot(raw / "robot-0001.mcap", n=4)
    f.write_human(raw / "human-0001.mcap", n=6)
    f.write_calibration(raw / "calib-0001.mcap")
    index = write_index(raw, tmp_path / "sessions.yaml")
    assert index["human"] == {
        "human-0001": {"file": "data/raw/human-0001.mcap", "calibration": "calib-0001", "bucket": "b0000"}
    }
    assert index["robot"] == {"robot-0001": {"file": "data/raw/robot-0001.mcap", "bucket": "b0000"}}
    assert sorted(index["episodes"]) == ["human-0001", "robot-0001"]
    assert index["episodes"]["human-0001"]["kind"] == "human"
    assert list(index["calibration"]) == ["calib-0001"]
    first = (tmp_path / "sessions.yaml").read_bytes()
    write_index(raw, tmp_path / "sessions.yaml")
    assert (tmp_path / "sessions.yaml").read_bytes() == first
    assert load_index(tmp_path / "sessions.yaml") == yaml.safe_load(first)


def test_human_session_without_its_calibration_is_an_error(tmp_path: Path) -> None:
    f.write_human(tmp_path / "human-0001.mcap", n=6)
    with pytest.raises(SessionError, match="calibration session 'calib-0001' is not in the raw store"):
        write_index(tmp_path, tmp_path / "sessions.yaml")


def test_duplicate_session_ids_are_an_error(tmp_path: Path) -> None:
    f.write_robot(tmp_path / "a.mcap", n=4)
    f.write_robot(tmp_path / "b.mcap", n=4)
    with pytest.raises(SessionError, match="duplicate_session"):
        write_index(tmp_path, tmp_path / "sessions.yaml")


def test_not_mcap_is_an_error_naming_the_file(tmp_path: Path) -> None:
    (tmp_path / "x.mcap").write_bytes(b"nope")
    with pytest.raises(SessionError, match=r"x\.mcap"):
        write_index(tmp_path, tmp_path / "sessions.yaml")


def test_sessions_keep_their_bucket_and_new_ones_get_a_new_bucket(tmp_path: Path) -> None:
    raw = tmp_path / "data" / "raw"
    raw.mkdir(parents=True)
    f.write_calibration(raw / "calib-0001.mcap")
    f.write_robot(raw / "robot-0002.mcap", n=4, session_id="robot-0002")
    index_path = tmp_path / "sessions.yaml"
    first = write_index(raw, index_path, bucket_size=2)
    assert {sid: e["bucket"] for sid, e in first["episodes"].items()} == {"robot-0002": "b0000"}
    manifest = (tmp_path / "pipelines/sessions/b0000/bucket.yaml").read_bytes()
    pipeline = (tmp_path / "pipelines/sessions/b0000/dvc.yaml").read_bytes()
    # robot-0001 sorts before robot-0002 but arrives later: it must not move robot-0002.
    f.write_robot(raw / "robot-0001.mcap", n=4)
    f.write_human(raw / "human-0001.mcap", n=6)
    second = write_index(raw, index_path, bucket_size=2)
    buckets = {sid: e["bucket"] for sid, e in second["episodes"].items()}
    assert buckets == {"robot-0002": "b0000", "human-0001": "b0001", "robot-0001": "b0001"}
    assert second["calibration"]["calib-0001"]["bucket"] == "b0000"
    assert (tmp_path / "pipelines/sessions/b0000/bucket.yaml").read_bytes() == manifest
    assert (tmp_path / "pipelines/sessions/b0000/dvc.yaml").read_bytes() == pipeline
    stages = yaml.safe_load((tmp_path / "pipelines/sessions/b0001/dvc.yaml").read_text())["stages"]
    assert list(stages) == ["ingest", "retarget", "prepare"]  # b0001 has no calibration session
    assert "data/calibration/calib-0001.json" in stages["retarget"]["deps"]
    # One output folder per bucket and stage, a folder per session in it.
    assert stages["prepare"]["outs"] == ["data/prepared/b0001"]
    assert stages["retarget"]["deps"][:2] == ["pipelines/sessions/b0001/bucket.yaml", "data/ingest/b0001"]
    # Repacking packs by id from scratch.
    repacked = write_index(raw, index_path, bucket_size=2, repack=True)
    assert {sid: e["bucket"] for sid, e in repacked["episodes"].items()} == {
        "human-0001": "b0000",
        "robot-0001": "b0001",
        "robot-0002": "b0001",
    }
    assert repacked["calibration"]["calib-0001"]["bucket"] == "b0000"


def test_a_removed_bucket_loses_its_folder(tmp_path: Path) -> None:
    raw = tmp_path / "raw"
    raw.mkdir()
    f.write_robot(raw / "robot-0001.mcap", n=4)
    write_index(raw, tmp_path / "sessions.yaml")
    (tmp_path / "pipelines/sessions/b0000/dvc.lock").write_text("stale: lock\n")
    (raw / "robot-0001.mcap").unlink()
    f.write_robot(raw / "robot-0002.mcap", n=4, session_id="robot-0002")
    write_index(raw, tmp_path / "sessions.yaml")
    assert sorted(p.name for p in (tmp_path / "pipelines/sessions").iterdir()) == ["b0001"]
