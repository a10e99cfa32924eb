"""Stage ``evaluate``: a policy rolled out in the simulated world, scored by the tasks' rubrics
(``data/evaluate/<model>/``: metrics.json, rollouts.parquet, tasks.png, table.md, the rollout
recordings and a contact sheet; see :mod:`motiontrans.evaluate.run`).

Params: ``evaluate`` (EvaluateConfig: policy, tasks, arrangements, seed set, scene, ensembling,
time limit, workers, transport: the model in this process or through a policy server).
``--policy`` overrides the section's policy, so the calibration runs (``--policy scripted``;
``--policy replay`` with the prepared, raw and calibration folders; ``--policy labels`` with the
shard dataset and the raw folder) read the same section. ``--scene`` and ``--distractors`` override
``evaluate.scene`` / ``evaluate.distractors`` (the generalisation evaluation: an unseen scene with
its clutter).
"""

from __future__ import annotations

from motiontrans.policy.kernels import torch_runtime

torch_runtime()  # before the first import of torch (below): the same float bits on any AVX2 machine

import dataclasses  # noqa: E402
from pathlib import Path  # noqa: E402

import typer  # noqa: E402

from motiontrans.errors import MotionTransError  # noqa: E402
from motiontrans.evaluate.run import EvaluateConfig, LabelInputs, ReplayInputs  # noqa: E402
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config  # noqa: E402

PARAMS_SECTION = "evaluate"
CONFIG_CLASS = EvaluateConfig


def run_evaluate(
    config: EvaluateConfig,
    out_dir: Path,
    model: Path | None,
    replay: ReplayInputs | None = None,
    replayable: Path | None = None,
    labels: LabelInputs | None = None,
) -> str:
    from motiontrans.evaluate.run import evaluate, timing_summary

    result = evaluate(config, out_dir, checkpoint=model, replay=replay, replayable=replayable, labels=labels)
    return result.table + timing_summary(result.timings)


def register(app: typer.Typer) -> None:
    @app.command("evaluate")
    def evaluate_command(
        out: Path = typer.Option(Path("data/evaluate/default"), "--out", help="Evaluation folder to write."),
        model: Path | None = typer.Option(None, "--model", help="Model folder (policy model)."),
        policy: str | None = typer.Option(None, "--policy", help="Override evaluate.policy."),
        prepared: Path = typer.Option(Path("data/prepared"), "--prepared", help="replay: prepared episodes."),
        raw: Path = typer.Option(Path("data/raw"), "--raw", help="replay, labels: the raw recordings."),
        dataset: Path = typer.Option(Path("data/dataset"), "--dataset", help="labels: the shard dataset."),
        scene: str | None = typer.Option(None, "--scene", help="Override evaluate.scene (a scene or mixed)."),
        distractors: bool | None = typer.Option(
            None, "--distractors/--no-distractors", help="Override evaluate.distractors."
        ),
        calibration: Path = typer.Option(
            Path("data/calibration"), "--calibration", help="replay: calibration results."
        ),
        replayable: Path | None = typer.Option(
            None, "--replayable", help="A replay run's metrics.json: the table's replayable column."
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """Roll a policy out on held-out arrangements in simulation; SR and Score per task."""
        setup_logging()
        try:
            config = stage_config(EvaluateConfig, params, PARAMS_SECTION)
            overrides = {"policy": policy, "scene": scene, "distractors": distractors}
            given = {key: value for key, value in overrides.items() if value is not None}
            if given:
                config = dataclasses.replace(config, **given)  # type: ignore[arg-type]
            replay = ReplayInputs(prepared, raw, calibration) if config.policy == "replay" else None
            recorded = config.policy == "labels" or config.arrangement_source == "recorded"
            labels = LabelInputs(dataset, raw) if recorded else None
            typer.echo(run_evaluate(config, out, model, replay, replayable, labels))
        except MotionTransError as exc:
            raise fail(exc) from exc
