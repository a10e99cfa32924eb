"""Params section ``train`` (plus the ``policy`` section, held whole as ``policy``)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from motiontrans.config import added_field
from motiontrans.policy.config import PolicyConfig


@dataclass(frozen=True)
class TrainConfig:
    """AdamW with a linear warmup then a cosine decay to ``min_lr_ratio * lr``; EMA of the weights.

    Defaults are the CPU preset of the embedded default (a few hundred steps in about 2 minutes on
    2 cores). The paper: lr 5e-4, batch 1024, 300 epochs, DINOv2-base.
    """

    policy: PolicyConfig = PolicyConfig()  # from the ``policy`` section
    steps: int = 200
    batch_size: int = 16
    lr: float = 5e-4
    encoder_lr_scale: float = 0.1  # a pretrained encoder learns at lr x 0.1 (paper); a random init at lr
    weight_decay: float = 1e-6
    warmup_steps: int = 20
    min_lr_ratio: float = 0.0
    ema_decay: float = 0.999  # the EMA's ceiling; it warms up (power 0.75) from 0
    ema_power: float = 0.75
    color_jitter: float = 0.2  # brightness / contrast / saturation in [1 - s, 1 + s]
    seed: int = 0
    checkpoint_every: int = 50  # atomic resume checkpoint every K steps
    num_workers: int = 2  # batch-building threads
    # torch intra-op threads. A parallel reduction's float rounding depends on how the work is split,
    # which can change with the machine's load, so bit-identical runs (deterministic mode on CPU)
    # use one thread unless a number is given: 0 means 1 there, else torch's default.
    threads: int = 0
    device: Literal["cpu", "cuda", "auto"] = "cpu"  # auto: cuda when there is one
    deterministic: bool = True  # torch deterministic algorithms (bit-identical resume on CPU)
    # Open-loop validation on the loader's held-out episodes every K steps and at the end (0: off);
    # on this many samples of them, the same ones at every step (see motiontrans.train.validate).
    validate_every: int = added_field(0)
    validation_samples: int = added_field(64)
    # Clip the gradient's global L2 norm to this before the optimizer step (None: no clipping); the
    # norm before clipping is logged as train/grad_norm either way.
    grad_clip_norm: float | None = added_field(None)

    def __post_init__(self) -> None:
        if self.steps < 1 or self.batch_size < 1 or self.checkpoint_every < 1:
            raise ValueError("steps, batch_size and checkpoint_every must be at least 1")
        if self.lr <= 0 or not 0 <= self.min_lr_ratio <= 1:
            raise ValueError("lr must be positive and min_lr_ratio in [0, 1]")
        if self.warmup_steps < 0 or self.num_workers < 1 or self.threads < 0:
            raise ValueError("warmup_steps and threads must be >= 0, num_workers >= 1")
        if not 0 <= self.ema_decay < 1:
            raise ValueError("ema_decay must be in [0, 1)")
        if self.validate_every < 0 or self.validation_samples < 1:
            raise ValueError("validate_every must be >= 0 (0: off) and validation_samples at least 1")
        if self.grad_clip_norm is not None and self.grad_clip_norm <= 0:
            raise ValueError("grad_clip_norm must be positive (null: no clipping)")

    def lr_factor(self, step: int) -> float:
        """Multiplier of the base learning rate at ``step`` (0-based)."""
        import math

        if step < self.warmup_steps:
            return (step + 1) / self.warmup_steps
        span = max(1, self.steps - self.warmup_steps)
        progress = min(1.0, (step - self.warmup_steps) / span)
        return self.min_lr_ratio + (1 - self.min_lr_ratio) * 0.5 * (1 + math.cos(math.pi * progress))
