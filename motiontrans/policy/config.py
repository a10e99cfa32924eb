"""Params section ``policy``: the model's architecture and its diffusion process."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Literal

from motiontrans.config import added_field
from motiontrans.errors import ConfigError

# The image encoders' names (``motiontrans.policy.encoders.ENCODERS`` registers a factory for each;
# a test holds the two equal). Named here so that reading a config needs no torch.
ENCODER_NAMES: tuple[str, ...] = ("dinov2_base", "dinov2_small", "keypoint_cnn", "small_cnn")


@dataclass(frozen=True)
class PolicyConfig:
    """Multi-task Diffusion Policy. Defaults are the small CPU preset; the paper preset is
    ``encoder: dinov2_base``, ``image_size: 224``, ``down_dims: [256, 512, 1024]``."""

    encoder: str = "small_cnn"  # ENCODER_NAMES: keypoint_cnn | small_cnn | dinov2_small | dinov2_base
    pretrained_dir: Path | None = (
        None  # local weights folder for dinov2 (never downloaded); none: random init
    )
    image_size: int = 64  # the encoder's input (square), resized from the shard images on tensors
    crop_ratio: float = 0.95  # random crop at train time, centre crop at inference
    image_features: int = 64  # per image, after the encoder's projection
    cnn_channels: tuple[int, ...] = (16, 32, 64)  # small_cnn: one stride-2 stage each
    task_embedding_dim: int = 16
    proprio_hidden: int = 128
    proprio_layers: int = 4  # the proprio MLP's linear layers
    proprio_features: int = 64
    down_dims: tuple[int, ...] = (64, 128)  # U-Net widths (paper: 256, 512, 1024)
    kernel_size: int = 5
    n_groups: int = 8
    step_embedding_dim: int = 32  # diffusion-step embedding
    train_timesteps: int = 100  # DDPM steps at training
    inference_steps: int = 16  # DDIM steps at inference
    beta_schedule: Literal["squaredcos_cap_v2", "linear", "scaled_linear"] = "squaredcos_cap_v2"
    clip_sample: bool = True  # actions are normalised to about [-1, 1]
    # What the U-Net predicts: the added noise (``epsilon``, Diffusion Policy) or the clean chunk
    # (``sample``). Measured on the small CPU preset: noise prediction learns little at high noise
    # levels (the one-step clean-chunk error at t = 90 stayed above the label variance).
    prediction: Literal["epsilon", "sample"] = added_field("epsilon")
    keypoints: int = added_field(32)  # keypoint_cnn: spatial-softmax keypoints (2 features each)

    def __post_init__(self) -> None:
        if self.image_size < 8:
            raise ValueError("image_size must be at least 8")
        if not 0.0 < self.crop_ratio <= 1.0:
            raise ValueError("crop_ratio must be in (0, 1]")
        if not self.down_dims or not self.cnn_channels:
            raise ValueError("down_dims and cnn_channels must not be empty")
        if any(d % self.n_groups for d in self.down_dims):
            raise ValueError("every down_dims width must be a multiple of n_groups")
        if self.proprio_layers < 1:
            raise ValueError("proprio_layers must be at least 1")
        if self.keypoints < 1:
            raise ValueError("keypoints must be at least 1")
        if self.prediction not in ("epsilon", "sample"):
            raise ValueError("prediction must be epsilon or sample")
        if not 1 <= self.inference_steps <= self.train_timesteps:
            raise ValueError("inference_steps must be in 1..train_timesteps")
        if self.encoder not in ENCODER_NAMES:  # the message the encoder registry gives
            known = ", ".join(sorted(ENCODER_NAMES))
            raise ConfigError(f"unknown image encoder {self.encoder!r} (known: {known})")
