"""``motiontrans eval-sheet SHEET --recordings DIR [--out DIR]``: score a real-robot evaluation.

Checks the filled-in rubric sheet (``motiontrans rubric-sheet``) against the rollout recordings and
the task registry; every problem is one line on stderr (exit 1). A clean sheet is scored exactly as
the sim evaluator scores (rubric stages in order, SR and Score per task, human and robot means) and
written as ``metrics.json`` + ``tasks.png`` in ``--out`` (default: beside the sheet), the layout of
the sim evaluation's folder, so ``dvc exp show`` and ``dvc plots`` put both side by side.
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Annotated

import typer

from motiontrans.evaluate.sheet import check_sheet, write_results


def eval_sheet(
    sheet: Annotated[Path, typer.Argument(help="The filled-in rubric sheet (CSV).", show_default=False)],
    recordings: Annotated[
        Path, typer.Option("--recordings", help="Folder of the rollouts' recordings (<rollout_id>.mcap).")
    ],
    out: Annotated[
        Path | None, typer.Option("--out", help="Output folder (default: the sheet's folder).")
    ] = None,
) -> None:
    """Check a real-robot rubric sheet and write its SR/Score (metrics.json, tasks.png)."""
    result = check_sheet(sheet, recordings)
    if not result.ok:
        for problem in result.problems:
            typer.echo(problem, err=True)
        typer.echo(f"{len(result.problems)} problem(s); nothing written", err=True)
        raise typer.Exit(code=1)
    folder = out if out is not None else sheet.parent
    metrics = write_results(folder, result.outcomes, f"real robot: {sheet.stem}")
    typer.echo(json.dumps(metrics["mean"], sort_keys=True))
    typer.echo(f"{len(result.outcomes)} rollout(s) scored -> {folder}")


def register(app: typer.Typer) -> None:
    app.command("eval-sheet")(eval_sheet)
