"""Stage ``prepare`` (per session): ingest images + retarget trajectory -> one prepared episode.

Slows human sessions down (default 2.25, per task overridable), resamples every session onto the
policy grid (default 10 fps), centre-crops and resizes the shown camera frames to 224x224 JPEGs.
See ``motiontrans.dataset.timeline`` for the exact time mapping and ``docs/dataset-format.md``.
Params section ``prepare`` maps onto :class:`PrepareConfig`.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Literal

import typer

from motiontrans.dataset.images import ImageTransform
from motiontrans.dataset.prepare import PreparedEpisode, prepare_session, write_prepared
from motiontrans.errors import MotionTransError
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

PARAMS_SECTION = "prepare"


@dataclass(frozen=True)
class PrepareConfig:
    fps: float = 10.0  # policy rate
    human_slowdown: float = 2.25  # human motion played this many times slower
    task_slowdown: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))  # per human task
    crop_width: int = 640  # centre crop, given at the reference size and scaled with the frame
    crop_height: int = 480
    crop_reference_width: int = 1280
    crop_reference_height: int = 720
    image_width: int = 224  # output size after the crop
    image_height: int = 224
    jpeg_quality: int = 90
    interpolation: Literal["area", "linear", "cubic"] = "area"

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ValueError("fps must be positive")
        factors = [self.human_slowdown, *self.task_slowdown.values()]
        if any(f <= 0 for f in factors):
            raise ValueError("slowdown factors must be positive")
        self.transform()  # validates the image fields

    def transform(self) -> ImageTransform:
        """The image part of the config as the dataset package's transform."""
        return ImageTransform(
            crop_width=self.crop_width,
            crop_height=self.crop_height,
            reference_width=self.crop_reference_width,
            reference_height=self.crop_reference_height,
            out_width=self.image_width,
            out_height=self.image_height,
            jpeg_quality=self.jpeg_quality,
            interpolation=self.interpolation,
        )


CONFIG_CLASS = PrepareConfig


def run_prepare(
    ingest_dir: Path | str,
    retarget_dir: Path | str,
    out_dir: Path | str,
    config: PrepareConfig = PrepareConfig(),
) -> PreparedEpisode:
    """Prepare one session (``ingest/<id>``, ``retarget/<id>``) into ``out_dir`` (atomically)."""
    episode = prepare_session(
        Path(ingest_dir),
        Path(retarget_dir),
        fps=config.fps,
        slowdown=config.task_slowdown,
        human_default_slowdown=config.human_slowdown,
        transform=config.transform(),
    )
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


def register(app: typer.Typer) -> None:
    @app.command("prepare")
    def prepare_command(
        ingest: Path = typer.Option(..., "--ingest", help="The session's ingest folder (ingest/<id>)."),
        retarget: Path = typer.Option(
            ..., "--retarget", help="The session's retarget folder (retarget/<id>)."
        ),
        out: Path = typer.Option(..., "--out", help="Prepared episode folder to write (prepared/<id>)."),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """One session -> slowed, resampled episode with 224x224 JPEGs (per-session stage)."""
        setup_logging()
        try:
            episode = run_prepare(ingest, retarget, out, stage_config(PrepareConfig, params, PARAMS_SECTION))
        except MotionTransError as exc:
            raise fail(exc) from exc
        typer.echo(summary_line(episode))
