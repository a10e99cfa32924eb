"""Ingest of whole sessions: timeline, repairs, trims, drops and rejections, determinism."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq
import pytest

from motiontrans import interim
from motiontrans.ingest.session import IngestConfig, ingest_session
from tests.ingest import factories as f


@pytest.fixture
def config() -> IngestConfig:
    return IngestConfig(min_frames=4)


def _read(out: Path) -> tuple[dict, dict]:
    facts = json.loads((out / interim.FACTS_FILE).read_text())
    table = pq.read_table(out / interim.FRAMES_FILE).to_pydict() if facts["status"] == "ok" else {}
    return facts, table


def test_human_session_on_camera_timeline(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", n=30, static=5, speed=0.01)
    ingest_session(raw, tmp_path / "out", config)
    facts, table = _read(tmp_path / "out")
    assert facts["status"] == "ok" and facts["session_kind"] == "human"
    # The headset samples 5 ms after each frame, so the first camera frame precedes the first hand
    # sample and is dropped as an untracked edge; the wrist rests over samples 0..5 (< 5 mm moved
    # until sample 5 + 0.5), so frames up to the last rest frame are trimmed.
    assert facts["counts"]["untracked_edge_camera_frames"] == 1
    assert facts["n_frames"] == len(table["t_ns"]) == facts["counts"]["kept_camera_frames"]
    assert table["frame_index"] == list(range(facts["n_frames"]))
    # Wrist x at camera time t: linear interpolation of the headset samples 5 ms later.
    wrist = np.array(table["hand_positions"]).reshape(-1, 26, 3)[:, 1, 0]
    t = np.array(table["t_ns"])
    sample = (t - f.T0 - f.HEADSET_OFFSET) / f.CAMERA_DT
    expected = np.where(sample < 5, 0.0, 0.01 * (sample - 5))
    np.testing.assert_allclose(wrist, np.maximum(expected, 0.0), atol=1e-12)
    assert wrist[0] < 0.005 <= wrist[2]
    assert facts["counts"]["sync_skew_ms_max"] == pytest.approx(5.0)
    images = pq.read_table(tmp_path / "out" / interim.IMAGES_FILE).to_pydict()
    assert images["jpeg"][0] == f.jpeg(table["image_index"][0])


def test_short_dropout_is_repaired_and_counted(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", dropouts=(12, 13))
    ingest_session(raw, tmp_path / "out", config)
    facts, table = _read(tmp_path / "out")
    assert facts["status"] == "ok"
    assert facts["counts"]["repaired_gaps"] == 1 and facts["counts"]["repaired_samples"] == 2
    repaired = np.array(table["image_index"])[np.array(table["hand_repaired"])]
    assert repaired.tolist() == [12, 13, 14]  # camera frames strictly inside the bridged interval
    wrist = np.array(table["hand_positions"]).reshape(-1, 26, 3)[:, 1, 0]
    assert np.all(np.diff(wrist) >= 0)  # interpolated across, not the repeated stale value


def test_long_dropout_rejects_with_reason(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", dropouts=(10, 11, 12, 13))
    facts = ingest_session(raw, tmp_path / "out", config)
    assert facts["status"] == "rejected"
    assert (
        "tracking_lost" in facts["reason"] and "4 samples" in facts["reason"] and str(raw) in facts["reason"]
    )
    assert not (tmp_path / "out" / interim.FRAMES_FILE).exists()


def test_timestamp_gap_rejects(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", gap_after=15)
    facts = ingest_session(raw, tmp_path / "out", config)
    assert facts["status"] == "rejected" and "timestamp_gap" in facts["reason"]


def test_abandoned_take_is_dropped(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", abandon=True)
    facts = ingest_session(raw, tmp_path / "out", config)
    assert facts["status"] == "dropped" and "abandoned" in facts["reason"]
    assert facts["session_id"] == "human-0001"


def test_unreadable_file_is_rejected_not_raised(tmp_path: Path, config: IngestConfig) -> None:
    raw = tmp_path / "bad.mcap"
    raw.write_bytes(b"not an mcap file at all")
    facts = ingest_session(raw, tmp_path / "out", config)
    assert facts["status"] == "rejected" and "bad.mcap" in facts["reason"]


def test_robot_session(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_robot(tmp_path / "r.mcap", n=20, static=3)
    ingest_session(raw, tmp_path / "out", config)
    facts, table = _read(tmp_path / "out")
    assert facts["status"] == "ok" and facts["T_base_camera"][0][3] == 0.5
    # The state is sampled 1 ms after each frame: frame 0 precedes it and is an edge frame.
    assert facts["counts"]["unsynchronised_edge_camera_frames"] == 1
    x = np.array(table["flange_position"])[:, 0]
    assert x[0] < 0.4 + 0.005 and np.all(np.diff(x) >= 0)
    np.testing.assert_allclose(
        np.array(table["hand_joints"])[:, 0], np.array(table["action_hand_joints"])[:, 0]
    )


def test_rerun_is_byte_identical(tmp_path: Path, config: IngestConfig) -> None:
    raw = f.write_human(tmp_path / "h.mcap", dropouts=(9,))
    ingest_session(raw, tmp_path / "a", config)
    ingest_session(raw, tmp_path / "b", config)
    for name in (interim.FRAMES_FILE, interim.IMAGES_FILE, interim.FACTS_FILE):
        assert (tmp_path / "a" / name).read_bytes() == (tmp_path / "b" / name).read_bytes()
