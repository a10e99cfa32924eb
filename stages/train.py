"""Stage ``train``: the shards -> a multi-task Diffusion Policy (``data/models/<name>/``).

Params: ``train`` (TrainConfig, holding the ``policy`` section whole), ``loader`` (+ ``chunking``)
for what a sample is and the cotraining weights, and ``prepare`` for the image transform the shards
were built with (it travels in the checkpoint, so ``act`` crops and resizes the same way).
Human-only, robot-only and cotrained runs differ only in the ``loader`` params. Resumable: a
killed run rerun with the same params continues from ``--state`` (see motiontrans.train.state).
"""

from __future__ import annotations

from motiontrans.policy.kernels import torch_runtime

torch_runtime()  # before the first import of torch (below): the same float bits on any AVX2 machine

from pathlib import Path  # noqa: E402

import typer  # noqa: E402

from motiontrans.dataset.images import ImageTransform  # noqa: E402
from motiontrans.dataset.loader import LoaderConfig  # noqa: E402
from motiontrans.dataset.prepare import PrepareConfig  # noqa: E402
from motiontrans.errors import MotionTransError  # noqa: E402
from motiontrans.train.config import TrainConfig  # noqa: E402
from motiontrans.train.state import default_state_dir  # noqa: E402
from stages.common import PARAMS_OPTION, fail, setup_logging, stage_config  # noqa: E402

PARAMS_SECTION = "train"
CONFIG_CLASS = TrainConfig
SHARED_SECTIONS = ("policy",)  # the model's section, held whole as TrainConfig.policy


def run_train(
    dataset_dir: Path,
    out_dir: Path,
    config: TrainConfig,
    loader: LoaderConfig,
    image_transform: ImageTransform,
    state_dir: Path | None = None,
    *,
    progress: bool = True,
) -> str:
    from motiontrans.train.loop import train

    state = state_dir if state_dir is not None else default_state_dir(out_dir)
    result = train(dataset_dir, out_dir, config, loader, image_transform, state, progress=progress)
    assert result is not None
    resumed = f", resumed at step {result.resumed_from}" if result.resumed_from else ""
    return (
        f"train: {result.steps} steps{resumed}, final loss {result.final_loss:.4f}, "
        f"{result.samples_per_s:.1f} samples/s (data wait {100 * result.data_wait_share:.0f}%) -> {out_dir}"
    )


def register(app: typer.Typer) -> None:
    @app.command("train")
    def train_command(
        dataset: Path = typer.Option(Path("data/dataset"), "--dataset", help="The shards."),
        out: Path = typer.Option(Path("data/models/default"), "--out", help="Model folder to write."),
        state: Path | None = typer.Option(
            None, "--state", help="Resume state folder (default: <out>.state beside --out)."
        ),
        params: Path | None = PARAMS_OPTION,
        progress: bool = typer.Option(True, "--progress/--no-progress", help="Progress bar on stderr."),
    ) -> None:
        """Train the policy on the shards (resumable; metrics and plots through dvclive)."""
        setup_logging()
        try:
            config = stage_config(TrainConfig, params, PARAMS_SECTION, SHARED_SECTIONS)
            loader = stage_config(LoaderConfig, params, "loader", ("chunking",))
            image_transform = stage_config(PrepareConfig, params, "prepare").transform()
            typer.echo(run_train(dataset, out, config, loader, image_transform, state, progress=progress))
        except MotionTransError as exc:
            raise fail(exc) from exc
