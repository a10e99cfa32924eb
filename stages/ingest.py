"""Stage ``ingest`` (per session, run per bucket of sessions): raw MCAP -> camera-timeline Parquet +
encoded images + facts."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import typer

from motiontrans.buckets import read_bucket
from motiontrans.errors import MotionTransError
from motiontrans.ingest.session import IngestConfig, ingest_session
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

log = logging.getLogger(__name__)

PARAMS_SECTION = "ingest"
CONFIG_CLASS = IngestConfig


def run_ingest(raw_path: Path, out_dir: Path, config: IngestConfig) -> dict[str, Any]:
    """Ingest one session; the output folder is replaced atomically. Returns the session facts."""
    return ingest_session(raw_path, out_dir, config)


def run_ingest_bucket(manifest: Path, out_root: Path, config: IngestConfig) -> list[dict[str, Any]]:
    """Ingest every episode of a bucket into ``out_root/<id>``, in one process; a bad session is
    written as rejected (its reason) and the bucket goes on."""
    bucket, files = read_bucket(manifest)
    return [
        run_ingest(files[s.session_id], Path(out_root) / s.session_id, config)
        for s in bucket.of_kind("human", "robot")
    ]


def _line(facts: dict[str, Any], out: Path) -> str:
    return f"{facts['session_id']}: {facts['status']} ({facts['n_frames']} frames) -> {out}"


def register(app: typer.Typer) -> None:
    @app.command("ingest")
    def ingest_command(
        raw: Path | None = typer.Argument(None, exists=True, dir_okay=False, help="Raw session (.mcap)."),
        out: Path = typer.Option(
            ..., "--out", help="Output folder for this session (with --bucket: the folder of sessions)."
        ),
        bucket: Path | None = typer.Option(
            None, "--bucket", exists=True, dir_okay=False, help="A bucket manifest: ingest all its episodes."
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """Validate and decode one human or robot session (or a bucket's) onto its camera timeline."""
        setup_logging()
        if (raw is None) == (bucket is None):
            raise typer.BadParameter("give either a raw session or --bucket")
        try:
            config = stage_config(IngestConfig, params, "ingest")
            if bucket is not None:
                for facts in run_ingest_bucket(bucket, out, config):
                    typer.echo(_line(facts, out / str(facts["session_id"])))
                return
            assert raw is not None
            facts = run_ingest(raw, out, config)
        except MotionTransError as exc:
            raise fail(exc) from exc
        typer.echo(_line(facts, out))
