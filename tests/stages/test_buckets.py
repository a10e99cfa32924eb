"""The per-session stages' ``--bucket`` mode: one process over a bucket gives, byte for byte, what
one process per session gives; a bad session is written as rejected and the bucket goes on."""

from __future__ import annotations

from pathlib import Path

import pytest
import yaml
from typer.testing import CliRunner

from motiontrans.buckets import read_bucket
from motiontrans.calibration import CalibrationConfig
from motiontrans.dataset.prepare import PrepareConfig
from motiontrans.index import write_index
from motiontrans.ingest.session import IngestConfig
from motiontrans.retarget.config import RetargetConfig
from motiontrans.testing.dagrepo import tree_digest
from stages import calibrate, ingest, prepare, retarget
from tests.ingest import factories as f


@pytest.fixture(scope="module")
def repo(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A raw store with a calibration stub (it fails to calibrate), a human session that needs it,
    two robot sessions and one robot session whose frames are corrupt; indexed into one bucket."""
    root = tmp_path_factory.mktemp("bucket")
    raw = root / "data/raw"
    raw.mkdir(parents=True)
    f.write_calibration(raw / "calib-0001.mcap")
    f.write_human(raw / "human-0001.mcap", n=16)
    f.write_robot(raw / "robot-0001.mcap", n=14)
    f.write_robot(raw / "robot-0002.mcap", n=14, session_id="robot-0002", speed=0.02)
    f.write_robot(raw / "robot-0003.mcap", n=14, session_id="robot-0003", corrupt_frames=tuple(range(14)))
    write_index(raw, root / "sessions.yaml")
    return root


def run_per_session(repo: Path, out: Path) -> None:
    bucket, files = read_bucket(repo / "pipelines/sessions/b0000/bucket.yaml")
    for s in bucket.of_kind("calibration"):
        calibrate.calibrate_or_record(
            files[s.session_id], out / "calibration" / f"{s.session_id}.json", CalibrationConfig()
        )
    for s in bucket.of_kind("human", "robot"):
        sid = s.session_id
        ingest.run_ingest(files[sid], out / "ingest" / sid, IngestConfig())
        cal = out / "calibration" / f"{s.calibration}.json" if s.calibration else None
        retarget.run_retarget(out / "ingest" / sid, cal, out / "retarget" / sid, RetargetConfig())
        prepare.run_prepare(
            out / "ingest" / sid, out / "retarget" / sid, out / "prepared" / sid, PrepareConfig()
        )


def run_bucket(repo: Path, out: Path) -> None:
    manifest = repo / "pipelines/sessions/b0000/bucket.yaml"
    calibrate.run_calibrate_bucket(manifest, out / "calibration", CalibrationConfig())
    ingest.run_ingest_bucket(manifest, out / "ingest", IngestConfig())
    retarget.run_retarget_bucket(
        manifest, out / "ingest", out / "calibration", out / "retarget", RetargetConfig()
    )
    prepare.run_prepare_bucket(manifest, out / "ingest", out / "retarget", out / "prepared", PrepareConfig())


def test_bucket_mode_writes_what_per_session_runs_write(repo: Path, tmp_path: Path) -> None:
    run_per_session(repo, tmp_path / "one")
    run_bucket(repo, tmp_path / "all")
    one, together = tree_digest(tmp_path / "one"), tree_digest(tmp_path / "all")
    assert together == one
    names = {p.split("/")[1] for p in one if p.startswith("prepared/")}
    assert names == {"human-0001", "robot-0001", "robot-0002", "robot-0003"}


def test_bad_sessions_are_rejected_with_their_reason_and_the_bucket_goes_on(
    repo: Path, tmp_path: Path
) -> None:
    run_bucket(repo, tmp_path)
    facts = {
        sid: yaml.safe_load((tmp_path / "ingest" / sid / "facts.json").read_text())
        for sid in ("robot-0001", "robot-0003")
    }
    assert facts["robot-0001"]["status"] == "ok"
    assert facts["robot-0003"]["status"] == "rejected" and "robot-0003.mcap" in facts["robot-0003"]["reason"]
    human = yaml.safe_load((tmp_path / "retarget/human-0001/facts.json").read_text())
    assert human["status"] == "rejected" and "calib-0001" in human["reason"]  # its calibration failed
    assert (tmp_path / "prepared/robot-0002").is_dir()


def test_the_generated_stages_run_through_the_cli(
    repo: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    """The bucket pipeline's command lines, as DVC runs them from the repository root."""
    from commands.cli import app

    stages = yaml.safe_load((repo / "pipelines/sessions/b0000/dvc.yaml").read_text())["stages"]
    assert list(stages) == ["calibrate", "ingest", "retarget", "prepare"]
    monkeypatch.chdir(repo)
    runner = CliRunner()
    for name, stage in stages.items():
        argv = stage["cmd"].split()[1:]
        argv = [a for a in argv if a not in ("--params", "params.yaml")]
        result = runner.invoke(app, argv)
        assert result.exit_code == 0, (name, result.output)
        for out in stage["outs"]:
            assert (repo / out).exists(), (name, out)
    run_per_session(Path("."), tmp_path / "ref")  # relative raw paths, as the CLI reads them here
    reference = tree_digest(tmp_path / "ref")
    calibrations = {k: v for k, v in reference.items() if k.startswith("calibration/")}
    assert tree_digest(repo / "data/calibration") == {
        k.removeprefix("calibration/"): v for k, v in calibrations.items()
    }
    for root in ("ingest", "retarget", "prepared"):  # the bucket's folder holds the session folders
        found = {f"{root}/{k}": v for k, v in tree_digest(repo / "data" / root / "b0000").items()}
        assert found == {k: v for k, v in reference.items() if k.startswith(root + "/")}, root
