"""``motiontrans index``: write the session index and the session buckets' pipelines."""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.buckets import DEFAULT_BUCKET_SIZE
from motiontrans.errors import MotionTransError
from stages.common import fail


def register(app: typer.Typer) -> None:
    @app.command("index")
    def index_command(
        raw: Path = typer.Argument(Path("data/raw"), help="Raw session store to scan for *.mcap."),
        out: Path = typer.Option(Path("sessions.yaml"), "--out", help="Index file to write."),
        bucket_size: int = typer.Option(
            DEFAULT_BUCKET_SIZE, "--bucket-size", min=1, help="Most sessions a new bucket holds."
        ),
        repack: bool = typer.Option(
            False,
            "--repack",
            help="Forget the buckets sessions had and pack them afresh (reruns every bucket).",
        ),
    ) -> None:
        """Scan the raw store; (re)write the session index and, beside it, the pipelines of the
        session buckets (pipelines/sessions/<bucket>/), which dvc repro collects."""
        from motiontrans.index import write_index

        try:
            index = write_index(raw, out, bucket_size=bucket_size, repack=repack)
        except MotionTransError as exc:
            raise fail(exc) from exc
        counts = ", ".join(f"{len(index[k])} {k}" for k in ("calibration", "human", "robot"))
        buckets = {e["bucket"] for k in ("calibration", "episodes") for e in index[k].values()}
        typer.echo(f"{out}: {counts} in {len(buckets)} bucket(s)")
