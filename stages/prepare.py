"""Stage ``prepare`` (per session, run per bucket of sessions): ingest images + retarget trajectory
-> one prepared episode.

Slows human sessions down (default 2.25, per task overridable), resamples every session onto the
policy grid (default 10 fps), centre-crops and resizes the shown camera frames to 224x224 JPEGs.
See ``motiontrans.dataset.timeline`` for the exact time mapping and ``docs/dataset-format.md``.
Params section ``prepare`` maps onto :class:`PrepareConfig`.
"""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.buckets import read_bucket
from motiontrans.dataset.prepare import PrepareConfig, PreparedEpisode, prepare_session, write_prepared
from motiontrans.errors import MotionTransError
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

PARAMS_SECTION = "prepare"


CONFIG_CLASS = PrepareConfig


def run_prepare(
    ingest_dir: Path | str,
    retarget_dir: Path | str,
    out_dir: Path | str,
    config: PrepareConfig = PrepareConfig(),
) -> PreparedEpisode:
    """Prepare one session (``ingest/<id>``, ``retarget/<id>``) into ``out_dir`` (atomically)."""
    episode = prepare_session(Path(ingest_dir), Path(retarget_dir), config)
    write_prepared(episode, Path(out_dir))
    return episode


def summary_line(episode: PreparedEpisode) -> str:
    m = episode.meta
    if episode.skipped:
        return f"{m['session_id']}: skipped ({m['status']}: {m['reason']})"
    return (
        f"{m['session_id']}: {m['embodiment']} {m['task_name']}, {m['raw']['trajectory_rows']} raw samples "
        f"({m['raw']['duration_s']:.2f} s) -> {m['length']} steps at {m['fps']:g} fps "
        f"(slowdown {m['slowdown']:g}), {m['distinct_images']} frames decoded"
    )


def run_prepare_bucket(
    manifest: Path | str,
    ingest_root: Path | str,
    retarget_root: Path | str,
    out_root: Path | str,
    config: PrepareConfig = PrepareConfig(),
) -> list[PreparedEpisode]:
    """Prepare every episode of a bucket (``<root>/<id>`` each) in one process."""
    bucket, _ = read_bucket(manifest)
    return [
        run_prepare(Path(ingest_root) / sid, Path(retarget_root) / sid, Path(out_root) / sid, config)
        for sid in (s.session_id for s in bucket.of_kind("human", "robot"))
    ]


def register(app: typer.Typer) -> None:
    @app.command("prepare")
    def prepare_command(
        ingest: Path = typer.Option(
            ...,
            "--ingest",
            help="The session's ingest folder (ingest/<id>; with --bucket: the bucket's folder).",
        ),
        retarget: Path = typer.Option(
            ...,
            "--retarget",
            help="The session's retarget folder (retarget/<id>; with --bucket: the bucket's).",
        ),
        out: Path = typer.Option(
            ...,
            "--out",
            help="Prepared episode folder to write (prepared/<id>; with --bucket: the bucket's).",
        ),
        bucket: Path | None = typer.Option(
            None, "--bucket", exists=True, dir_okay=False, help="A bucket manifest: prepare all its episodes."
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """One session (or a bucket's) -> slowed, resampled episode with 224x224 JPEGs."""
        setup_logging()
        try:
            config = stage_config(PrepareConfig, params, PARAMS_SECTION)
            if bucket is not None:
                episodes = run_prepare_bucket(bucket, ingest, retarget, out, config)
            else:
                episodes = [run_prepare(ingest, retarget, out, config)]
        except MotionTransError as exc:
            raise fail(exc) from exc
        for episode in episodes:
            typer.echo(summary_line(episode))
