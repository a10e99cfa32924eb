"""Stage ``synth``: record a synthetic collection campaign (robot teleoperation, human VR takes and
their calibration sessions) from the MuJoCo collection world.

    motiontrans synth --out DIR [--tasks a,b] [--episodes N] [--scene NAME|mixed] [--seed S]
                      [--size WxH] [--anchor-noise-mm X] [--abandon-share F] [--preview PNG]
                      [--params params.yaml]

Params section ``synth`` maps onto :class:`motiontrans.sim.synth.SynthConfig`; options given on
the command line override the file's values. Exit 0 when every session was written (and
validated), 2 with one line on stderr for bad options or params.
"""

from __future__ import annotations

import re
from pathlib import Path
from typing import Any

import typer

from motiontrans.config import from_mapping, to_mapping
from motiontrans.errors import ConfigError, MotionTransError
from motiontrans.sim.synth import SynthConfig
from stages.common import PARAMS_OPTION, fail, stage_config

PARAMS_SECTION = "synth"
CONFIG_CLASS = SynthConfig


def _size(text: str) -> tuple[int, int]:
    match = re.fullmatch(r"\s*(\d+)\s*[xX]\s*(\d+)\s*", text)
    if not match:
        raise ConfigError(f"--size: expected WxH (e.g. 1280x720), got {text!r}")
    return int(match.group(1)), int(match.group(2))


def build_config(params: Path | None, overrides: dict[str, Any]):
    """The stage config: the params section (or defaults) with the given overrides, re-validated."""

    base = to_mapping(stage_config(SynthConfig, params, PARAMS_SECTION))
    base.update({k: v for k, v in overrides.items() if v is not None})
    return from_mapping(SynthConfig, base, where=PARAMS_SECTION)


def register(app: typer.Typer) -> None:
    @app.command("synth")
    def synth_command(
        out: Path | None = typer.Option(None, "--out", help="Directory to write the sessions into."),
        tasks: str | None = typer.Option(None, "--tasks", help="Comma-separated task names (see --list)."),
        episodes: int | None = typer.Option(None, "--episodes", help="Sessions per task."),
        scene: str | None = typer.Option(None, "--scene", help="Scene name, or 'mixed'."),
        seed: int | None = typer.Option(None, "--seed", help="Campaign seed."),
        size: str | None = typer.Option(None, "--size", help="Image size WxH (default 1280x720)."),
        anchor_noise_mm: float | None = typer.Option(
            None, "--anchor-noise-mm", help="Calibration anchor noise."
        ),
        abandon_share: float | None = typer.Option(None, "--abandon-share", help="Share of discarded takes."),
        preview: Path | None = typer.Option(None, "--preview", help="Write a PNG contact sheet here."),
        params: Path | None = PARAMS_OPTION,
        quiet: bool = typer.Option(False, "--quiet", "-q", help="No progress bar."),
        list_tasks: bool = typer.Option(False, "--list", help="List the tasks and scenes, then exit."),
    ) -> None:
        """Record simulated robot and human sessions (MCAP + ground-truth sidecars) into --out."""
        from motiontrans.sim.synth import synth

        if list_tasks:
            _list()
            return
        if out is None:
            typer.echo("error: --out is required", err=True)
            raise typer.Exit(code=2)
        try:
            overrides: dict[str, Any] = {
                "tasks": [t.strip() for t in tasks.split(",") if t.strip()] if tasks is not None else None,
                "episodes": episodes,
                "scene": scene,
                "seed": seed,
                "anchor_noise_mm": anchor_noise_mm,
                "abandon_share": abandon_share,
            }
            if size is not None:
                overrides["width"], overrides["height"] = _size(size)
            config = build_config(params, overrides)
            result = synth(config, out, preview=preview, progress=not quiet)
        except MotionTransError as exc:
            raise fail(exc) from exc
        counts = {k: sum(s.kind == k for s in result.sessions) for k in ("robot", "human")}
        n_cal = len(result.calibrations)
        typer.echo(
            f"synth: {counts['robot']} robot, {counts['human']} human, {n_cal} calibration session(s) "
            f"-> {out}" + (f"; preview {preview}" if preview else "")
        )


def _list() -> None:
    from motiontrans.sim.scenes import SCENES
    from motiontrans.sim.tasks import TASKS

    for name in TASKS:
        task = TASKS.get(name)
        typer.echo(f"{name:20s} {task.embodiment:6s} {task.prompt}")
    typer.echo("scenes: " + ", ".join(SCENES) + ", mixed")
