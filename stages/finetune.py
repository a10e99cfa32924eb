"""Stage ``finetune``: a trained policy + a few robot demos a task -> a finetuned policy.

Params: ``finetune`` only (FinetuneConfig); everything else (policy, loader, image transform,
normalisers, task vocabulary) comes from the pretrained checkpoint, which must have been trained on
the same shards. ``finetune.from_scratch`` is the paper's from-scratch baseline. Resumable like
``train`` (``--state``).
"""

from __future__ import annotations

from motiontrans.policy.kernels import torch_runtime

torch_runtime()  # before the first import of torch (below): the same float bits on any AVX2 machine

from pathlib import Path  # noqa: E402

import typer  # noqa: E402

from motiontrans.errors import MotionTransError  # noqa: E402
from motiontrans.train.finetune import FinetuneConfig  # noqa: E402
from motiontrans.train.state import default_state_dir  # noqa: E402
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config  # noqa: E402

PARAMS_SECTION = "finetune"
CONFIG_CLASS = FinetuneConfig


def run_finetune(
    checkpoint: Path,
    dataset_dir: Path,
    out_dir: Path,
    config: FinetuneConfig,
    state_dir: Path | None = None,
    *,
    progress: bool = True,
) -> str:
    from motiontrans.train.finetune import finetune

    state = state_dir if state_dir is not None else default_state_dir(out_dir)
    result = finetune(checkpoint, dataset_dir, out_dir, config, state, progress=progress)
    assert result is not None
    start = "from scratch" if config.from_scratch else f"from {checkpoint}"
    resumed = f", resumed at step {result.resumed_from}" if result.resumed_from else ""
    return (
        f"finetune: {start}, {config.shots} demos x {len(config.tasks)} task(s), {result.steps} steps"
        f"{resumed}, final loss {result.final_loss:.4f} -> {out_dir}"
    )


def register(app: typer.Typer) -> None:
    @app.command("finetune")
    def finetune_command(
        checkpoint: Path = typer.Option(
            Path("data/models/default"), "--from", help="The trained policy folder to start from."
        ),
        dataset: Path = typer.Option(Path("data/dataset"), "--dataset", help="The shards it was trained on."),
        out: Path = typer.Option(Path("data/models/finetuned"), "--out", help="Model folder to write."),
        state: Path | None = typer.Option(
            None, "--state", help="Resume state folder (default: <out>.state beside --out)."
        ),
        params: Path | None = PARAMS_OPTION,
        progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    ) -> None:
        """Finetune a trained policy on a few robot demos per task (resumable)."""
        setup_logging()
        try:
            config = stage_config(FinetuneConfig, params, PARAMS_SECTION)
            typer.echo(run_finetune(checkpoint, dataset, out, config, state, progress=progress))
        except MotionTransError as exc:
            raise fail(exc) from exc
