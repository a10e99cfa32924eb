"""``motiontrans rubric-sheet --task T [--task T2] --rollouts N --policy-id ID --out SHEET``.

Writes the empty rubric sheet of a real-robot evaluation: one row per rollout (arrangements 1..N of
each task), one column per rubric stage of the tasks (from the task registry), ``success`` and
``notes``. The policy id is the one ``serve-policy`` announces (``metadata.policy_id``); the rollout
ids are the file names the client records under (``<rollout_id>.mcap``).
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from motiontrans.errors import ConfigError
from motiontrans.evaluate.sheet import rubric_sheet
from motiontrans.io import write_bytes_atomic


def rubric_sheet_command(
    tasks: Annotated[list[str], typer.Option("--task", help="A task of the registry (repeat for more).")],
    rollouts: Annotated[int, typer.Option("--rollouts", help="Arrangements per task.")],
    policy_id: Annotated[str, typer.Option("--policy-id", help="The served policy's id.")],
    out: Annotated[Path, typer.Option("--out", help="The sheet to write (CSV).")],
    prefix: Annotated[str, typer.Option("--prefix", help="Rollout id prefix.")] = "real",
) -> None:
    """Write the empty rubric sheet of a real-robot evaluation."""
    try:
        text = rubric_sheet(tasks, rollouts, policy_id, prefix=prefix)
    except (ConfigError, ValueError) as exc:
        raise typer.BadParameter(str(exc)) from None
    write_bytes_atomic(out, text.encode())
    typer.echo(f"{out}: {len(text.splitlines()) - 1} rollout row(s)")


def register(app: typer.Typer) -> None:
    app.command("rubric-sheet")(rubric_sheet_command)
