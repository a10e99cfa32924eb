"""``motiontrans preset NAME``: a named params set (``learn``, ``gpu``; motiontrans.findings.presets).

``--apply PARAMS`` writes the preset into that params.yaml (comments kept); then ``make demo``
builds and evaluates it. Without ``--apply`` it prints the preset and the ``dvc exp run`` line of
its run part.
"""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.errors import MotionTransError
from stages.common import fail


def register(app: typer.Typer) -> None:
    @app.command("preset")
    def preset_command(
        name: str = typer.Argument(..., help="The preset: learn | gpu."),
        apply: Path | None = typer.Option(None, "--apply", help="Write the preset into this params.yaml."),
    ) -> None:
        """Print a named params set, or write it into params.yaml (--apply)."""
        from motiontrans.findings.presets import PRESETS, apply_preset_file, preset_text

        try:
            preset = PRESETS.get(name)
            if apply is None:
                typer.echo(preset_text(preset), nl=False)
                return
            changed = apply_preset_file(apply, preset)
            typer.echo(f"{apply}: preset {preset.name}, {len(changed)} key(s) changed: {', '.join(changed)}")
        except MotionTransError as exc:
            raise fail(exc) from exc
