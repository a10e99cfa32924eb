"""Image encoders, chosen by name (``PolicyConfig.encoder``).

Each factory returns an :class:`Encoder`: a module mapping normalised images (B, 3, S, S) to
features (B, image_features), and whether pretrained weights were loaded (the model card says so).

- ``small_cnn``: our own small CNN (GroupNorm + ReLU stride-2 stages, global average pool) for CPU
  runs; no torchvision. The pool throws away *where* things are (measured: shuffling the images
  across a batch changed its sampled chunks by 3%), so it is kept for comparison only.
- ``keypoint_cnn``: the same kind of CNN with its last stage at stride 1 (a finer map), then
  Diffusion Policy's spatial-softmax head: ``keypoints`` 1x1-conv heat maps, each turned into its
  expected image coordinates (x, y in [-1, 1]), projected to ``image_features``. Keypoints are
  *where* features are: what a policy needs to reach for an object that moves between arrangements.
- ``dinov2_small`` / ``dinov2_base``: ``transformers``' ``Dinov2Model`` (CLS token), weights from
  the local folder ``PolicyConfig.pretrained_dir`` when given, a random init otherwise. Nothing is
  ever downloaded. ``transformers`` is imported only when one of them is built, so the package works
  without it and asking for dinov2 then is a one-line error.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import torch
from torch import nn

from motiontrans.errors import ConfigError
from motiontrans.policy.config import PolicyConfig
from motiontrans.registry import Registry

# ImageNet statistics (DINOv2 was trained with them; the CNN uses them too, for one image path).
IMAGE_MEAN = (0.485, 0.456, 0.406)
IMAGE_STD = (0.229, 0.224, 0.225)


@dataclass
class Encoder:
    module: nn.Module
    pretrained: bool


EncoderFactory = Callable[["PolicyConfig"], Encoder]
ENCODERS: Registry[EncoderFactory] = Registry("image encoder")


class SmallCNN(nn.Module):
    def __init__(self, channels: tuple[int, ...], out_features: int, groups: int = 8) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        previous = 3
        for width in channels:
            layers += [
                nn.Conv2d(previous, width, kernel_size=3, stride=2, padding=1),
                nn.GroupNorm(min(groups, width), width),
                nn.ReLU(),
            ]
            previous = width
        self.body = nn.Sequential(*layers)
        self.head = nn.Linear(previous, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.body(x).mean(dim=(2, 3)))


@ENCODERS.register("small_cnn")
def small_cnn(config: PolicyConfig) -> Encoder:
    return Encoder(SmallCNN(config.cnn_channels, config.image_features), pretrained=False)


class SpatialSoftmax(nn.Module):
    """Feature map (B, C, H, W) -> keypoints (B, 2K): per 1x1-conv heat map the softmax-weighted
    mean of the pixel coordinates (x then y, each in [-1, 1] over the map)."""

    coords: torch.Tensor

    def __init__(self, channels: int, keypoints: int, height: int, width: int) -> None:
        super().__init__()
        self.heat = nn.Conv2d(channels, keypoints, kernel_size=1)
        ys, xs = torch.meshgrid(
            torch.linspace(-1.0, 1.0, height), torch.linspace(-1.0, 1.0, width), indexing="ij"
        )
        self.register_buffer("coords", torch.stack([xs.reshape(-1), ys.reshape(-1)], dim=1), persistent=False)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        heat = self.heat(x).flatten(2)  # (B, K, H*W)
        attention = torch.softmax(heat, dim=-1)
        return (attention @ self.coords).flatten(1)  # (B, K * 2)


class KeypointCNN(nn.Module):
    """Stride-2 GroupNorm + ReLU stages but the last (stride 1), then :class:`SpatialSoftmax`."""

    def __init__(
        self, channels: tuple[int, ...], keypoints: int, image_size: int, out_features: int, groups: int = 8
    ) -> None:
        super().__init__()
        layers: list[nn.Module] = []
        previous, size = 3, image_size
        for i, width in enumerate(channels):
            stride = 1 if i == len(channels) - 1 and len(channels) > 1 else 2
            layers += [
                nn.Conv2d(previous, width, kernel_size=3, stride=stride, padding=1),
                nn.GroupNorm(min(groups, width), width),
                nn.ReLU(),
            ]
            previous = width
            size = (size - 1) // stride + 1  # kernel 3, padding 1
        self.body = nn.Sequential(*layers)
        self.pool = SpatialSoftmax(previous, keypoints, size, size)
        self.head = nn.Linear(2 * keypoints, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.pool(self.body(x)))


@ENCODERS.register("keypoint_cnn")
def keypoint_cnn(config: PolicyConfig) -> Encoder:
    module = KeypointCNN(config.cnn_channels, config.keypoints, config.image_size, config.image_features)
    return Encoder(module, pretrained=False)


class Dinov2Encoder(nn.Module):
    """CLS token of a Dinov2Model, projected to ``out_features``."""

    def __init__(self, backbone: Any, hidden: int, out_features: int) -> None:
        super().__init__()
        self.backbone = backbone
        self.head = nn.Linear(hidden, out_features)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.head(self.backbone(pixel_values=x).last_hidden_state[:, 0])


# The published DINOv2 ViT-S/14 and ViT-B/14 shapes (for the random init).
# (hidden size, layers, attention heads)
_DINOV2_SHAPES: dict[str, tuple[int, int, int]] = {
    "dinov2_small": (384, 12, 6),
    "dinov2_base": (768, 12, 12),
}


def _dinov2(name: str) -> EncoderFactory:
    def build(config: PolicyConfig) -> Encoder:
        try:
            from transformers import Dinov2Config, Dinov2Model
        except ImportError:
            raise ConfigError(
                f"policy.encoder {name}: needs the 'transformers' package (pip install transformers), "
                "or use small_cnn"
            ) from None
        if config.pretrained_dir is not None:
            if not (config.pretrained_dir / "config.json").is_file():
                raise ConfigError(f"{config.pretrained_dir}: policy.pretrained_dir holds no config.json")
            backbone = Dinov2Model.from_pretrained(str(config.pretrained_dir), local_files_only=True)
            pretrained = True
        else:
            hidden, layers, heads = _DINOV2_SHAPES[name]
            shape = Dinov2Config(
                image_size=config.image_size,
                hidden_size=hidden,
                num_hidden_layers=layers,
                num_attention_heads=heads,
            )
            backbone = Dinov2Model(shape)
            pretrained = False
        hidden = int(backbone.config.hidden_size)
        return Encoder(Dinov2Encoder(backbone, hidden, config.image_features), pretrained=pretrained)

    return build


for _name in _DINOV2_SHAPES:
    ENCODERS.add(_name, _dinov2(_name))
