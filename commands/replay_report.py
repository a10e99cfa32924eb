"""``motiontrans replay-report --prepared P --raw R --calibration C --out DIR [--rollouts RUN]``.

Re-runs every human episode's replay (``evaluate --policy replay``, the params' ``evaluate``
section) with per-tick contact forces and writes the failure analysis to ``DIR``: ``report.md``,
``summary.json`` and one PNG a replay (:mod:`motiontrans.evaluate.replay_report`). ``--rollouts``:
an evaluation folder whose ``rollouts.parquet`` the re-run must reproduce.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from motiontrans.errors import MotionTransError


def replay_report_command(
    out: Annotated[Path, typer.Option("--out", help="The report folder to write.")],
    prepared: Annotated[Path, typer.Option("--prepared", help="The prepare stage's output.")] = Path(
        "data/prepared"
    ),
    raw: Annotated[Path, typer.Option("--raw", help="The raw recordings.")] = Path("data/raw"),
    calibration: Annotated[Path, typer.Option("--calibration", help="The calibrate stage's output.")] = Path(
        "data/calibration"
    ),
    params: Annotated[Path, typer.Option("--params", help="Params file (section evaluate).")] = Path(
        "params.yaml"
    ),
    rollouts: Annotated[
        Path | None, typer.Option("--rollouts", help="A replay evaluation folder to check against.")
    ] = None,
) -> None:
    """Failure analysis of the replayed human episodes: closure, paths, contacts, first missed stage."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from motiontrans.config import load_params
    from motiontrans.evaluate.replay_report import replay_report
    from motiontrans.evaluate.run import EvaluateConfig, ReplayInputs

    try:
        config = load_params(params, "evaluate", EvaluateConfig)
        facts = replay_report(
            config,
            ReplayInputs(prepared, raw, calibration),
            out,
            rollouts=rollouts / "rollouts.parquet" if rollouts is not None else None,
        )
    except MotionTransError as exc:
        raise typer.BadParameter(str(exc)) from None
    ok = sum(f["success"] for f in facts)
    typer.echo(f"{out}: {len(facts)} replays, {ok} succeed")
    for f in facts:
        if not f["success"]:
            typer.echo(f"  {f['task']} {f['session']}: first missed stage {f['first_missed']}")


def register(app: typer.Typer) -> None:
    app.command("replay-report")(replay_report_command)
