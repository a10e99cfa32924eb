"""Weighted cotraining: per-sample loss weights per source, as specified."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

import numpy as np
import pytest

from motiontrans.dataset.loader import LoaderConfig, ShardDataset, cotrain_weights
from motiontrans.errors import ConfigError

HUMAN, ROBOT = 0, 1


def test_episode_count_weighting_is_the_reference_rule() -> None:
    emb = np.array([HUMAN, HUMAN, HUMAN, ROBOT, ROBOT])
    length = np.array([23, 16, 13, 8, 11])
    w, alpha = cotrain_weights(LoaderConfig(cotrain_alpha=0.5), emb, length)
    assert alpha == 0.5
    # before renormalising: human (1 - a) / 3 per sample, robot a / 2 per sample
    raw = np.where(emb == ROBOT, 0.5 / 2, 0.5 / 3)
    np.testing.assert_allclose(w, raw * length.sum() / (raw * length).sum())
    assert np.sum(w * length) == pytest.approx(length.sum())  # mean per-sample weight 1


def test_episode_spread_gives_each_source_exactly_its_share() -> None:
    emb = np.array([HUMAN, HUMAN, HUMAN, ROBOT, ROBOT])
    length = np.array([23, 16, 13, 8, 11])
    n = length.sum()
    for a in (0.5, 0.3):
        w, _ = cotrain_weights(LoaderConfig(cotrain_alpha=a, cotrain_weighting="episode_spread"), emb, length)
        per_sample_sum = w * length
        assert per_sample_sum[emb == ROBOT].sum() == pytest.approx(a * n)
        assert per_sample_sum[emb == HUMAN].sum() == pytest.approx((1 - a) * n)
        # and every episode of a source carries the same total
        np.testing.assert_allclose(per_sample_sum[emb == HUMAN], (1 - a) * n / 3)


def test_alpha_from_dataset_sizes() -> None:
    emb = np.array([HUMAN, HUMAN, HUMAN, ROBOT, ROBOT])
    length = np.full(5, 10)
    _, alpha = cotrain_weights(LoaderConfig(cotrain_alpha=None), emb, length)
    assert alpha == pytest.approx(3 / 5)  # a = |D_h| / (|D_h| + |D_r|)


def test_single_source_gets_weight_one() -> None:
    w, _ = cotrain_weights(LoaderConfig(), np.array([ROBOT, ROBOT]), np.array([5, 9]))
    np.testing.assert_allclose(w, 1.0)
    w, _ = cotrain_weights(LoaderConfig(cotrain_alpha=1.0), np.array([HUMAN]), np.array([5]))
    np.testing.assert_allclose(w, 1.0)  # a = 1 leaves human nothing; with no robot data fall back


def test_dataset_weights_sum_per_source(make_shards: Callable[..., Path]) -> None:
    root = make_shards()
    ds = ShardDataset(root, LoaderConfig(cotrain_alpha=0.5, cotrain_weighting="episode_spread"))
    emb = ds.sample_embodiment
    assert ds.sample_weight[emb == ROBOT].sum() == pytest.approx(0.5 * len(ds), rel=1e-6)
    assert ds.sample_weight[emb == HUMAN].sum() == pytest.approx(0.5 * len(ds), rel=1e-6)
    batch = ds[[0, 70]]
    np.testing.assert_allclose(batch["weight"].numpy(), ds.sample_weight[[0, 70]])
    ds = ShardDataset(root, LoaderConfig())  # reference rule: robot a / 2, human (1 - a) / 3 per sample
    ratio = ds.sample_weight[emb == ROBOT][0] / ds.sample_weight[emb == HUMAN][0]
    assert ratio == pytest.approx(3 / 2)
    assert ds.sample_weight.mean() == pytest.approx(1.0)


def test_unknown_weighting_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="episode_count"):
        LoaderConfig(cotrain_weighting="nope")
