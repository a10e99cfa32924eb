"""Stage ``shards``: run function, CLI command, params section, incremental additions."""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Callable
from pathlib import Path

import pytest
import typer
from typer.testing import CliRunner

from motiontrans.dataset.prepare import PrepareConfig
from motiontrans.io import write_json_atomic
from motiontrans.report import ReportConfig, build_report
from motiontrans.testing.dataset import write_session
from stages import shards as stage
from stages.prepare import run_prepare
from tests.stages.test_prepare import corrupt_image

SMALL = PrepareConfig(image_width=32, image_height=32)


@pytest.fixture
def prepared(tmp_path: Path) -> Callable[..., Path]:
    def make(session_id: str, **kwargs: object) -> Path:
        ingest, retarget = write_session(tmp_path / "ingest", tmp_path / "retarget", session_id, **kwargs)
        out = tmp_path / "prepared" / session_id
        run_prepare(ingest, retarget, out, SMALL)
        return out

    return make


@pytest.fixture
def cli() -> Callable[..., object]:
    app = typer.Typer()
    app.callback()(lambda: None)
    stage.register(app)
    runner = CliRunner()
    return lambda *args: runner.invoke(app, list(map(str, args)))


def files_of(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_cli_takes_repeated_prepared_folders_and_its_params(
    tmp_path: Path, prepared: Callable[..., Path], cli: Callable[..., object]
) -> None:
    a = prepared("h-1", n_frames=31)
    prepared("r-1", kind="robot", n_frames=21, task="place_box")
    other = tmp_path / "elsewhere"
    ingest, retarget = write_session(
        tmp_path / "ingest", tmp_path / "retarget", "r-2", kind="robot", n_frames=9
    )
    run_prepare(ingest, retarget, other / "r-2", SMALL)
    params = tmp_path / "params.yaml"
    params.write_text("chunking: {}\nshards:\n  frames_per_shard: 8\n")
    result = cli(
        "shards",
        "--prepared",
        a,
        "--prepared",
        tmp_path / "prepared",
        "--prepared",
        other,
        "--out",
        tmp_path / "ds",
        "--params",
        params,
    )
    # h-1 is given twice (itself and inside prepared/): that is a duplicate
    assert result.exit_code == 2 and "shards.duplicate" in result.output
    result = cli(
        "shards",
        "--prepared",
        tmp_path / "prepared",
        "--prepared",
        other,
        "--out",
        tmp_path / "ds",
        "--params",
        params,
    )
    assert result.exit_code == 0, result.output
    info = json.loads((tmp_path / "ds/meta/info.json").read_text())
    assert info["totals"]["episodes"] == 3 and info["totals"]["frames"] == 23 + 11 + 5
    assert info["image_store"]["frames_per_shard"] == 8 and info["image_store"]["shard_files"] == 6
    # one file per 8 frames of each episode: 23 -> 3, 11 -> 2, 5 -> 1
    assert "3 episodes (1 human, 2 robot), 39 frames, 2 tasks, 6 image shard file(s)" in result.output


def test_skipped_sessions_are_listed_not_shipped(tmp_path: Path, prepared: Callable[..., Path]) -> None:
    prepared("h-1")
    ingest, retarget = write_session(tmp_path / "ingest", tmp_path / "retarget", "h-2")
    write_json_atomic(
        ingest / "facts.json", {"session_id": "h-2", "status": "dropped", "reason": "abandoned"}
    )
    run_prepare(ingest, retarget, tmp_path / "prepared/h-2", SMALL)
    info = stage.run_shards([tmp_path / "prepared"], tmp_path / "ds")
    assert info["totals"]["episodes"] == 1 and info["totals"]["skipped_sessions"] == 1
    assert info["skipped_sessions"] == [
        {"session_id": "h-2", "status": "ingest: dropped", "reason": "abandoned"}
    ]


def test_session_prepare_rejected_is_listed_not_shipped(
    tmp_path: Path, prepared: Callable[..., Path]
) -> None:
    ok = {"status": "ok", "reason": ""}  # as ingest writes them (the synthetic facts have no status)
    prepared("h-1", extra_facts=ok)
    prepared("r-1", kind="robot", extra_facts=ok)
    ingest, retarget = write_session(tmp_path / "ingest", tmp_path / "retarget", "h-2", extra_facts=ok)
    t_ns = corrupt_image(ingest, 0)  # frame 0 is shown by step 0
    episode = run_prepare(ingest, retarget, tmp_path / "prepared/h-2", SMALL)  # no exception
    reason = (
        f"{ingest / 'images.parquet'} [session h-2]: prepare.image_decode: "
        f"row 0 (frame_index 0, t_ns {t_ns}): JPEG does not decode"
    )
    assert episode.meta["status"] == "prepare: rejected" and episode.meta["reason"] == reason
    info = stage.run_shards([tmp_path / "prepared"], tmp_path / "ds")
    assert info["totals"]["episodes"] == 2 and info["totals"]["skipped_sessions"] == 1
    assert info["skipped_sessions"] == [
        {"session_id": "h-2", "status": "prepare: rejected", "reason": reason}
    ]
    # The report lists it as rejected too (ingest and retarget passed it as ok).
    (tmp_path / "calibration").mkdir()
    metrics = build_report(
        tmp_path / "ingest",
        tmp_path / "retarget",
        tmp_path / "calibration",
        tmp_path / "ds",
        tmp_path / "report",
        ReportConfig(),
    )
    assert metrics["sessions_by_status"] == {"ok": 2, "rejected": 1} and metrics["episodes"] == 2
    assert "| h-2 | human | pick_cup | rejected |" in (tmp_path / "report/report.md").read_text()


def test_adding_a_session_leaves_the_other_prepared_episodes_alone(
    tmp_path: Path, prepared: Callable[..., Path]
) -> None:
    prepared("h-1")
    prepared("r-1", kind="robot")
    stage.run_shards([tmp_path / "prepared"], tmp_path / "ds")
    before = files_of(tmp_path / "prepared")
    prepared("h-0", n_frames=12)  # the new session: only its own prepare runs
    assert {k: v for k, v in files_of(tmp_path / "prepared").items() if not k.startswith("h-0/")} == before
    info = stage.run_shards([tmp_path / "prepared"], tmp_path / "ds")
    assert info["totals"]["episodes"] == 3


def test_no_usable_episode_is_an_error(tmp_path: Path, cli: Callable[..., object]) -> None:
    (tmp_path / "empty").mkdir()
    result = cli("shards", "--prepared", tmp_path / "empty", "--out", tmp_path / "ds")
    assert result.exit_code == 2 and "shards.empty" in result.output
    with pytest.raises(ValueError):
        stage.ShardsConfig(frames_per_shard=0)


def test_installed_cli_dispatches_shards(tmp_path: Path, prepared: Callable[..., Path]) -> None:
    prepared("h-1", n_frames=10)
    result = subprocess.run(
        [
            sys.executable,
            "-m",
            "commands.cli",
            "shards",
            "--prepared",
            str(tmp_path / "prepared"),
            "--out",
            str(tmp_path / "ds"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert result.returncode == 0, result.stdout + result.stderr
    assert (tmp_path / "ds/meta/stats.json").is_file()


def test_leftovers_of_an_interrupted_write_are_not_episodes(
    tmp_path: Path, prepared: Callable[..., Path]
) -> None:
    """A killed ``prepare`` leaves ``.<id>.<random>.tmp/`` (maybe complete): shards must skip it."""
    import shutil

    from motiontrans.dataset.shards import ShardsConfig
    from stages.shards import run_shards

    episode = prepared("h1", kind="human")
    shutil.copytree(episode, episode.parent / ".h1.abc123.tmp")
    clean = run_shards([episode.parent], tmp_path / "with_leftover", ShardsConfig())
    assert clean["totals"]["episodes"] == 1


def test_unwritable_output_is_one_line_not_a_traceback(tmp_path: Path, prepared: Callable[..., Path]) -> None:
    episode = prepared("h1", kind="human")
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "commands.cli",
            "shards",
            "--prepared",
            str(episode.parent),
            "--out",
            str(blocker / "x"),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert "cannot write the shards" in done.stderr
