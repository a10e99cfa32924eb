"""Stage ``export_lerobot`` (not in the default target: ``exports/dvc.yaml``): the shards as a
LeRobotDataset v3.0 folder that LeRobot opens offline (``LeRobotDataset(repo_id, root=DIR)``).

The project never uploads; ``huggingface-cli upload <user>/<name> DIR . --repo-type dataset`` does
(docs/stages/export-lerobot.md). Params section ``export_lerobot`` maps onto :class:`ExportConfig`;
the shared ``loader`` section gives the cotraining weights.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import typer

from motiontrans.errors import MotionTransError
from motiontrans.lerobot.export import ExportConfig, export_lerobot
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config

PARAMS_SECTION = "export_lerobot"
CONFIG_CLASS = ExportConfig
SHARED_SECTIONS = ("loader",)  # cotrain_alpha / cotrain_weighting: one owner (the loader)


def run_export_lerobot(dataset: Path | str, out_dir: Path | str, config: ExportConfig) -> dict[str, Any]:
    return export_lerobot(Path(dataset), Path(out_dir), config)


def summary_line(info: dict[str, Any], out: Path) -> str:
    return (
        f"export-lerobot: {info['total_episodes']} episodes, {info['total_frames']} frames, "
        f"{info['total_tasks']} tasks, LeRobot {info['codebase_version']} -> {out}"
    )


def register(app: typer.Typer) -> None:
    @app.command("export-lerobot")
    def export_lerobot_command(
        dataset: Path = typer.Option(Path("data/dataset"), "--dataset", help="The shards."),
        out: Path = typer.Option(..., "--out", help="LeRobot dataset folder to write (replaced whole)."),
        images: str | None = typer.Option(
            None, "--images", help="jpeg (the JPEG bytes as they are) or video (AV1 mp4); default: params."
        ),
        include_franka_q: bool | None = typer.Option(
            None,
            "--include-franka-q/--no-franka-q",
            help="observation.joints.franka_q (0.0 on human frames) + franka_q_valid; default: params.",
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """The shards -> a LeRobotDataset v3.0 folder (never uploaded by the project)."""
        setup_logging()
        try:
            config = stage_config(ExportConfig, params, PARAMS_SECTION, SHARED_SECTIONS)
            if images is not None:
                config = dataclasses.replace(config, images=images)
            if include_franka_q is not None:
                config = dataclasses.replace(config, include_franka_q=include_franka_q)
            info = run_export_lerobot(dataset, out, config)
        except MotionTransError as exc:
            raise fail(exc) from exc
        except OSError as exc:
            typer.echo(f"error: {out}: cannot write the LeRobot dataset: {exc}", err=True)
            raise typer.Exit(code=2) from exc
        typer.echo(summary_line(info, out))
