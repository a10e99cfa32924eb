"""Stage ``ingest`` (per session): raw MCAP -> camera-timeline Parquet + encoded images + facts."""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import typer

from motiontrans.errors import MotionTransError
from motiontrans.ingest.session import IngestConfig, ingest_session
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

log = logging.getLogger(__name__)

PARAMS_SECTION = "ingest"
CONFIG_CLASS = IngestConfig


def run_ingest(raw_path: Path, out_dir: Path, config: IngestConfig) -> dict[str, Any]:
    """Ingest one session; the output folder is replaced atomically. Returns the session facts."""
    return ingest_session(raw_path, out_dir, config)


def register(app: typer.Typer) -> None:
    @app.command("ingest")
    def ingest_command(
        raw: Path = typer.Argument(..., exists=True, dir_okay=False, help="Raw session (.mcap)."),
        out: Path = typer.Option(..., "--out", help="Output folder for this session's artifacts."),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """Validate and decode one human or robot session onto its camera timeline."""
        setup_logging()
        try:
            facts = run_ingest(raw, out, stage_config(IngestConfig, params, "ingest"))
        except MotionTransError as exc:
            raise fail(exc) from exc
        typer.echo(f"{facts['session_id']}: {facts['status']} ({facts['n_frames']} frames) -> {out}")
