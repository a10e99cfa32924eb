"""Stage ``shards`` (aggregate): all prepared episodes -> the training shards + statistics.

Concatenates the prepared episodes in (embodiment, task, session_id) order, copies their JPEG bytes
into per-episode image arrays (no decoding), writes the Parquet tables, ``meta/info.json`` and
``meta/stats.json``. Over an existing ``--out`` it is incremental (the DVC stage is ``persist``):
only new episodes' image arrays and statistic sums are written, the episodes gone are deleted, the
metadata is rewritten (``motiontrans.dataset.shards``). Params section ``shards`` maps onto
:class:`ShardsConfig`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path
from typing import Any

import typer

from motiontrans.dataset.shards import ShardsConfig, build_shards, discover_episodes
from motiontrans.errors import MotionTransError
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

PARAMS_SECTION = "shards"


CONFIG_CLASS = ShardsConfig
SHARED_SECTIONS = ("chunking",)  # T_P, T_A, action start: one owner (motiontrans.dataset.chunking)


def run_shards(
    prepared: Sequence[Path | str], out_dir: Path | str, config: ShardsConfig = ShardsConfig()
) -> dict[str, Any]:
    """``prepared``: episode folders and/or folders of them. Returns ``meta/info.json``'s content."""
    return build_shards(discover_episodes(Path(p) for p in prepared), Path(out_dir), config)


def summary_line(info: dict[str, Any]) -> str:
    t = info["totals"]
    return (
        f"shards: {t['episodes']} episodes ({t['human_episodes']} human, {t['robot_episodes']} robot), "
        f"{t['frames']} frames, {t['tasks']} tasks, {info['image_store']['shard_files']} image shard "
        f"file(s), {info['image_store']['bytes'] / 1e6:.1f} MB JPEG; "
        f"{t['skipped_sessions']} session(s) skipped"
    )


def register(app: typer.Typer) -> None:
    @app.command("shards")
    def shards_command(
        prepared: list[Path] = typer.Option(
            ..., "--prepared", help="Prepared episode folder, or a folder of them; repeat for more."
        ),
        out: Path = typer.Option(..., "--out", help="Shard directory to write."),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """All prepared episodes -> Parquet + sharded zarr JPEG store + stats (aggregate stage)."""
        setup_logging()
        try:
            info = run_shards(
                prepared, out, stage_config(ShardsConfig, params, PARAMS_SECTION, SHARED_SECTIONS)
            )
        except MotionTransError as exc:
            raise fail(exc) from exc
        except OSError as exc:  # e.g. an unwritable --out: one line, not a traceback
            typer.echo(f"error: {out}: cannot write the shards: {exc}", err=True)
            raise typer.Exit(code=2) from exc
        typer.echo(summary_line(info))
