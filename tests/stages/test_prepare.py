"""Stage ``prepare``: run function, CLI command, params section, skipped sessions."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
import typer
from typer.testing import CliRunner

from motiontrans.dataset.images import decode_bgr
from motiontrans.dataset.schema import PREPARED_FORMAT_VERSION
from motiontrans.ingest.session import IngestConfig, ingest_session
from motiontrans.io import write_json_atomic
from motiontrans.recording.reader import read_session
from motiontrans.testing.dataset import write_session
from stages import prepare as stage
from stages.retarget import run_retarget
from tests.ingest import factories

SMALL = {"image_width": 32, "image_height": 32}


def corrupt_image(ingest_dir: Path, row: int) -> int:
    """Replace row ``row`` of ``images.parquet`` by bytes that do not decode; return its t_ns."""
    images = pq.read_table(ingest_dir / "images.parquet")
    jpegs = images.column("jpeg").to_pylist()
    jpegs[row] = b"\xff\xd8" + bytes(range(200))
    column = images.schema.get_field_index("jpeg")
    images = images.set_column(column, images.schema.field("jpeg"), pa.array(jpegs, type=pa.binary()))
    pq.write_table(images, ingest_dir / "images.parquet")
    return int(images.column("t_ns")[row].as_py())


@pytest.fixture
def session(tmp_path: Path) -> Callable[..., tuple[Path, Path]]:
    def make(session_id: str = "h-1", **kwargs: object) -> tuple[Path, Path]:
        return write_session(tmp_path / "ingest", tmp_path / "retarget", session_id, **kwargs)

    return make


@pytest.fixture
def cli() -> Callable[..., object]:
    app = typer.Typer()
    app.callback()(lambda: None)  # keep a command group, as the real CLI does
    stage.register(app)
    runner = CliRunner()
    return lambda *args: runner.invoke(app, list(map(str, args)))


def test_run_prepare_writes_the_episode_folder(
    tmp_path: Path, session: Callable[..., tuple[Path, Path]]
) -> None:
    ingest, retarget = session(n_frames=31)
    episode = stage.run_prepare(ingest, retarget, tmp_path / "prepared/h-1", stage.PrepareConfig(**SMALL))
    assert sorted(p.name for p in (tmp_path / "prepared/h-1").iterdir()) == [
        "episode.json",
        "frames.parquet",
        "images.parquet",
    ]
    meta = json.loads((tmp_path / "prepared/h-1/episode.json").read_text())
    assert meta == episode.meta
    assert meta["length"] == 23 and meta["slowdown"] == 2.25 and meta["image_width"] == 32
    assert stage.summary_line(episode).startswith("h-1: human pick_cup, 31 raw samples (1.00 s) -> 23 steps")


def test_cli_reads_its_params_section(
    tmp_path: Path, session: Callable[..., tuple[Path, Path]], cli: Callable[..., object]
) -> None:
    ingest, retarget = session(n_frames=31, task="fold_towel")
    params = tmp_path / "params.yaml"
    params.write_text(
        "prepare:\n  human_slowdown: 1.5\n  task_slowdown: {fold_towel: 3.0}\n  image_width: 48\n"
    )
    result = cli(
        "prepare", "--ingest", ingest, "--retarget", retarget, "--out", tmp_path / "out", "--params", params
    )
    assert result.exit_code == 0, result.output
    meta = json.loads((tmp_path / "out/episode.json").read_text())
    assert meta["slowdown"] == 3.0 and meta["length"] == 31 and meta["image_width"] == 48
    assert "31 steps at 10 fps (slowdown 3)" in result.output


def test_cli_reports_config_and_session_errors(
    tmp_path: Path, session: Callable[..., tuple[Path, Path]], cli: Callable[..., object]
) -> None:
    ingest, retarget = session()
    params = tmp_path / "params.yaml"
    params.write_text("prepare:\n  slowdown: 2\n")
    result = cli(
        "prepare", "--ingest", ingest, "--retarget", retarget, "--out", tmp_path / "out", "--params", params
    )
    assert result.exit_code == 2 and "unknown key" in result.output
    (retarget / "trajectory.parquet").unlink()
    result = cli("prepare", "--ingest", ingest, "--retarget", retarget, "--out", tmp_path / "out")
    assert result.exit_code == 2 and "trajectory.parquet" in result.output and "missing_file" in result.output
    assert not (tmp_path / "out").exists()


def test_rejected_session_becomes_a_skipped_marker(
    tmp_path: Path, session: Callable[..., tuple[Path, Path]], cli: Callable[..., object]
) -> None:
    ingest, retarget = session("r-9", kind="robot")
    write_json_atomic(
        ingest / "facts.json", {"session_id": "r-9", "status": "rejected", "reason": "camera gap 0.8 s"}
    )
    (retarget / "trajectory.parquet").unlink()  # retarget wrote nothing usable either
    result = cli("prepare", "--ingest", ingest, "--retarget", retarget, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert "r-9: skipped (ingest: rejected: camera gap 0.8 s)" in result.output
    meta = json.loads((tmp_path / "out/episode.json").read_text())
    assert meta["status"] == "ingest: rejected" and meta["length"] == 0


def test_undecodable_image_becomes_a_rejected_marker(
    tmp_path: Path, session: Callable[..., tuple[Path, Path]], cli: Callable[..., object]
) -> None:
    # An ingest output written before ingest checked its frames: row 12 is shown by step 9 (raw time
    # 9 * 0.1 s / 2.25 = 0.4 s = frame 12 at 30 fps).
    ingest, retarget = session(n_frames=31)
    t_ns = corrupt_image(ingest, 12)
    result = cli("prepare", "--ingest", ingest, "--retarget", retarget, "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    reason = (
        f"{ingest / 'images.parquet'} [session h-1]: prepare.image_decode: "
        f"row 12 (frame_index 12, t_ns {t_ns}): JPEG does not decode"
    )
    assert f"h-1: skipped (prepare: rejected: {reason})" in result.output
    meta = json.loads((tmp_path / "out/episode.json").read_text())
    # the digests of the two (empty) tables, which the shards' content keys build on
    for key, name in (("frames_sha256", "frames.parquet"), ("images_sha256", "images.parquet")):
        assert meta.pop(key) == hashlib.sha256((tmp_path / "out" / name).read_bytes()).hexdigest()
    assert meta == {
        "prepared_format_version": PREPARED_FORMAT_VERSION,
        "session_id": "h-1",
        "status": "prepare: rejected",
        "reason": reason,
        "embodiment": "human",
        "task_name": "pick_cup",
        "length": 0,
    }
    assert pq.read_table(tmp_path / "out/frames.parquet").num_rows == 0
    assert pq.read_table(tmp_path / "out/images.parquet").num_rows == 0


def test_step_on_a_repaired_frame_shows_the_nearest_good_frame(tmp_path: Path) -> None:
    # Robot session at 20 fps, raw frame 9 (t = 1.45 s) does not decode: ingest leaves it off the
    # timeline, and the 10 fps step that samples 1.45 s shows raw frame 8 (1.40 s; ties go earlier).
    raw = factories.write_robot(tmp_path / "r.mcap", n=20, corrupt_frames=(9,))
    ingest_session(raw, tmp_path / "ingest", IngestConfig(min_frames=4))
    run_retarget(tmp_path / "ingest", None, tmp_path / "retarget")
    episode = stage.run_prepare(
        tmp_path / "ingest", tmp_path / "retarget", tmp_path / "out", stage.PrepareConfig(**SMALL)
    )
    assert episode.meta["status"] == "ok"
    steps = episode.frames.to_pydict()
    shown = dict(zip(steps["source_t_ns"], steps["source_frame_index"], strict=True))
    assert shown[factories.T0 + 9 * 50_000_000] == 8
    assert 9 not in shown.values()


def test_source_frame_index_is_the_raw_camera_frame(tmp_path: Path) -> None:
    # Ingest trims the static start: the first kept frame is not raw frame 0. Every step's
    # source_frame_index names the raw frame of the recording whose bytes prepare decoded for that
    # step: read back from the MCAP and transformed again here, it gives the step's JPEG exactly.
    # (Ingest's image_index is the same code for both embodiments.)
    raw = factories.write_robot(tmp_path / "s.mcap", n=30, static=6)
    ingest_session(raw, tmp_path / "ingest", IngestConfig(min_frames=4))
    run_retarget(tmp_path / "ingest", None, tmp_path / "retarget")
    config = stage.PrepareConfig(**SMALL)
    episode = stage.run_prepare(tmp_path / "ingest", tmp_path / "retarget", tmp_path / "out", config)
    assert episode.meta["status"] == "ok"
    first_kept = pq.read_table(tmp_path / "ingest/frames.parquet").column("image_index")[0].as_py()
    assert first_kept >= 6
    steps = episode.frames.to_pydict()
    prepared = pq.read_table(tmp_path / "out/images.parquet").column("jpeg").to_pylist()
    transform = config.transform()
    with read_session(raw) as recording:
        raw_t = np.asarray(recording.images.t_ns)
        for k, (index, t) in enumerate(zip(steps["source_frame_index"], steps["source_t_ns"], strict=True)):
            assert index >= first_kept
            # the raw frame nearest the step's source time (among the kept ones)
            assert abs(int(raw_t[index]) - t) <= 50_000_000 // 2
            decoded = transform.encode(transform.apply(decode_bgr(recording.images.encoded(index))))
            assert decoded == prepared[k], f"step {k}: raw frame {index} is not the frame shown"
    assert steps["source_frame_index"][0] == first_kept


def test_config_validation() -> None:
    with pytest.raises(ValueError):
        stage.PrepareConfig(fps=0)
    with pytest.raises(ValueError):
        stage.PrepareConfig(crop_width=1281)
    assert stage.CONFIG_CLASS is stage.PrepareConfig and stage.PARAMS_SECTION == "prepare"


def test_installed_cli_dispatches_prepare(tmp_path: Path, session: Callable[..., tuple[Path, Path]]) -> None:
    ingest, retarget = session(n_frames=10)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "commands.cli",
            "prepare",
            "--ingest",
            str(ingest),
            "--retarget",
            str(retarget),
            "--out",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "out/episode.json").is_file()
