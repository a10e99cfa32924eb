"""Few-shot finetuning (params section ``finetune``): a trained policy, finetuned on ``shots`` robot
demos of each of ``tasks`` (the paper: 5 or 20 a task, lr 1e-4).

Everything but the finetuning params comes from the pretrained checkpoint: the policy and loader
params, the image transform, the normalisers and the task vocabulary. So the finetuned policy reads
observations exactly as the pretrained one did, and the run has to be on the shards the checkpoint
was trained on (their fingerprint is checked). ``from_scratch: true`` is the paper's baseline: the
same run, from a random init (seeded) instead of the pretrained weights.

Which demos: the first ``shots`` robot episodes of each task in episode order
(``LoaderConfig.episodes_per_task``), an error when a task has fewer.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

from motiontrans.config import from_mapping, to_mapping
from motiontrans.dataset.images import ImageTransform
from motiontrans.dataset.loader import LoaderConfig
from motiontrans.errors import ConfigError, SessionError
from motiontrans.policy.checkpoint import (
    EMA_WEIGHTS_FILE,
    METADATA_FILE,
    check_dataset,
    load_tensors,
    read_metadata,
)
from motiontrans.policy.transforms import affine_from_json
from motiontrans.train.config import TrainConfig
from motiontrans.train.loop import TrainResult, WarmStart, train


@dataclass(frozen=True)
class FinetuneConfig:
    """Params section ``finetune``. The paper finetunes with lr 1e-4, batch 256, 200 epochs; the
    defaults are the CPU preset of the embedded default."""

    tasks: tuple[str, ...] = ()  # finetune on these tasks' robot demos (required)
    shots: int = 5  # robot demos per task (paper: 5 or 20)
    from_scratch: bool = False  # baseline: random init instead of the pretrained weights
    steps: int = 100
    batch_size: int = 16
    lr: float = 1e-4
    warmup_steps: int = 10
    checkpoint_every: int = 50
    seed: int = 0

    def __post_init__(self) -> None:
        if not self.tasks:
            raise ConfigError("finetune.tasks: name at least one task")
        if self.shots < 1:
            raise ConfigError("finetune.shots must be at least 1")

    def train_config(self, pretrained: TrainConfig) -> TrainConfig:
        """The pretrained run's train params with this section's on top."""
        return replace(
            pretrained,
            steps=self.steps,
            batch_size=self.batch_size,
            lr=self.lr,
            warmup_steps=self.warmup_steps,
            checkpoint_every=self.checkpoint_every,
            seed=self.seed,
        )


@dataclass(frozen=True)
class FinetunePlan:
    train: TrainConfig
    loader: LoaderConfig
    image_transform: ImageTransform
    start: WarmStart


def _from_checkpoint(cls: type, meta: dict[str, Any], key: str, path: Path) -> Any:
    try:
        return from_mapping(cls, meta[key], key)
    except (ConfigError, KeyError, TypeError, ValueError) as exc:
        raise SessionError(path, f"unusable {key} metadata ({exc})", code="checkpoint.corrupt") from None


def plan_finetune(
    checkpoint_dir: Path | str, dataset_dir: Path | str, config: FinetuneConfig
) -> FinetunePlan:
    """What the finetuning run is, from the checkpoint and the finetune params (checks included)."""
    checkpoint_dir = Path(checkpoint_dir)
    meta = read_metadata(checkpoint_dir)
    check_dataset(checkpoint_dir, meta, dataset_dir)
    path = checkpoint_dir / METADATA_FILE
    unknown = sorted(set(config.tasks) - set(meta["tasks"]))
    if unknown:
        raise ConfigError(
            f"finetune.tasks: {', '.join(unknown)} not in the vocabulary of {path} "
            f"(known: {', '.join(meta['tasks'])})"
        )
    pretrained = _from_checkpoint(TrainConfig, meta.get("training", {}), "train", path)
    # The weights are loaded (or the run is from scratch): the encoder's own pretrained folder is not
    # needed again, except by a from-scratch run that starts from it.
    policy = replace(pretrained.policy, pretrained_dir=None) if not config.from_scratch else pretrained.policy
    loader = replace(
        _from_checkpoint(LoaderConfig, meta, "loader", path),
        tasks=tuple(config.tasks),
        embodiments=("robot",),
        episodes_per_task=config.shots,
        exclude_robot_tasks=(),  # pretraining held these demos out; finetuning is what they are for
    )
    image_transform = _from_checkpoint(ImageTransform, meta, "image_transform", path)
    weights_path = checkpoint_dir / EMA_WEIGHTS_FILE
    weights_bytes = weights_path.read_bytes() if weights_path.is_file() else b""
    start = WarmStart(
        weights=None if config.from_scratch else load_tensors(weights_path),
        digest=hashlib.sha256(weights_bytes).hexdigest(),
        normalizers=(
            affine_from_json(meta["normalizers"]["proprio"]),
            affine_from_json(meta["normalizers"]["action"]),
        ),
        pretrained_encoder=bool(meta.get("pretrained")) and not config.from_scratch,
        metadata={
            "from": checkpoint_dir.name,
            "from_weights_sha256": hashlib.sha256(weights_bytes).hexdigest(),
            "from_scratch": config.from_scratch,
            "finetune": to_mapping(config),
        },
    )
    return FinetunePlan(
        replace(config.train_config(pretrained), policy=policy), loader, image_transform, start
    )


def finetune(
    checkpoint_dir: Path | str,
    dataset_dir: Path | str,
    out_dir: Path | str,
    config: FinetuneConfig,
    state_dir: Path | str,
    *,
    stop_after: int | None = None,
    progress: bool = True,
) -> TrainResult | None:
    """Finetune the policy at ``checkpoint_dir`` into ``out_dir`` (resumable like training)."""
    plan = plan_finetune(checkpoint_dir, dataset_dir, config)
    return train(
        dataset_dir,
        out_dir,
        plan.train,
        plan.loader,
        plan.image_transform,
        state_dir,
        warm_start=plan.start,
        stop_after=stop_after,
        progress=progress,
    )
