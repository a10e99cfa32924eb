"""``motiontrans import-lerobot DIR --out data/raw/lerobot/ --camera-info FILE [--camera KEY]``:
a LeRobotDataset v3.0 of a Franka-like arm with a dexterous hand -> robot sessions (recording
format 1) that ``motiontrans index`` and the DAG take like recorded ones.

Refuses bad input with one line naming the file and the problem (exit 2); see
:mod:`motiontrans.lerobot.import_` for what the dataset must carry. A motiontrans export (our
``export-lerobot``) imports its robot episodes back: each episode's ``T_base_camera`` comes from the
export, the intrinsics of its frames from ``--camera-info``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motiontrans.errors import MotionTransError
from motiontrans.lerobot.import_ import CameraInfo, ImportConfig, import_lerobot
from stages.common import fail, setup_logging


def import_lerobot_command(
    root: Annotated[Path, typer.Argument(help="The LeRobot dataset folder (meta/info.json inside).")],
    out: Annotated[Path, typer.Option("--out", help="Folder for the session files.")] = Path(
        "data/raw/lerobot"
    ),
    camera_info: Annotated[
        Path | None,
        typer.Option(
            "--camera-info",
            help="JSON with K, D, width, height, T_base_camera (LeRobot has no place for them; "
            "for a motiontrans export the per-episode T_base_camera of the export is used).",
        ),
    ] = None,
    camera: Annotated[
        str | None, typer.Option("--camera", help="The image/video feature key (default: the only camera).")
    ] = None,
) -> None:
    """A LeRobot v3.0 robot dataset -> robot sessions in the recording format."""
    setup_logging()
    try:
        info = CameraInfo.from_json(camera_info) if camera_info is not None else None
        sessions = import_lerobot(root, out, info, ImportConfig(camera=camera))
    except MotionTransError as exc:
        raise fail(exc) from exc
    except OSError as exc:
        typer.echo(f"error: {out}: cannot write the sessions: {exc}", err=True)
        raise typer.Exit(code=2) from exc
    redone = sum(s.reencoded_images for s in sessions)
    frames = sum(s.frames for s in sessions)
    typer.echo(
        f"import-lerobot: {len(sessions)} robot session(s), {frames} frames, "
        f"{redone} image(s) JPEG-encoded on import -> {out}"
    )


def register(app: typer.Typer) -> None:
    app.command("import-lerobot")(import_lerobot_command)
