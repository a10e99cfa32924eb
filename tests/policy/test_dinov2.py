"""The DINOv2 encoders through transformers: a random init (never a download), and real loading
from a local folder that the test writes itself (a tiny ViT, not the published weights)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import pytest
import torch
from transformers import Dinov2Config, Dinov2Model

from motiontrans.errors import ConfigError
from motiontrans.policy.config import PolicyConfig
from motiontrans.policy.encoders import ENCODERS

TINY_VIT = {"hidden_size": 32, "num_hidden_layers": 1, "num_attention_heads": 2, "intermediate_size": 64}


def test_random_init_has_the_published_width_and_says_so() -> None:
    config = PolicyConfig(encoder="dinov2_small", image_size=28, image_features=8)
    encoder = ENCODERS.get("dinov2_small")(config)
    assert encoder.pretrained is False
    assert encoder.module.backbone.config.hidden_size == 384  # ViT-S/14
    out = encoder.module(torch.zeros(2, 3, 28, 28))
    assert out.shape == (2, 8)


def test_local_weights_load_exactly(tmp_path: Path) -> None:
    torch.manual_seed(0)
    saved = Dinov2Model(Dinov2Config(image_size=28, patch_size=14, **TINY_VIT))
    saved.save_pretrained(tmp_path / "dinov2")
    config = PolicyConfig(
        encoder="dinov2_base", image_size=28, image_features=8, pretrained_dir=tmp_path / "dinov2"
    )
    encoder = ENCODERS.get("dinov2_base")(config)
    assert encoder.pretrained is True
    loaded = encoder.module.backbone.state_dict()
    assert all(torch.equal(loaded[k], v) for k, v in saved.state_dict().items())
    with pytest.raises(ConfigError, match=r"no config\.json"):
        ENCODERS.get("dinov2_base")(replace(config, pretrained_dir=tmp_path / "missing"))
