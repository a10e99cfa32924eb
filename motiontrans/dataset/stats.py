"""Dataset statistics: state, proprio and action-chunk values, unified and per embodiment.

Every statistic is per dimension (15, ``schema.STATE_NAMES``) and pooled over the steps of the
window (all T_P history steps, all T_A chunk steps). Padded steps (outside the episode) are left
out: they are copies of edge frames and would over-weight episode ends.

Statistics merge from per-episode sums (:func:`episode_sums`, stored by the shards under
``meta/episode_stats/``, computed once per episode): count, sum, the sum of squared deviations from
the episode's own mean (``m2``, the numerically stable form of the sum of squares), min, max.
:func:`merge_sums` pools them exactly and independently of the episodes' order: ``mean`` =
fsum(sums) / count and ``M2`` = fsum over episodes of ``m2_e + n_e (mean_e - mean)^2`` (Chan et
al.'s pairwise update, with every term depending only on its episode and the pooled mean, and
``math.fsum`` exactly rounded whatever the order); ``std`` = sqrt(M2 / count) (population).
Quantiles do not merge from sums, so stats.json has none (format 2; the normalisers use min/max or
mean/std, and the LeRobot export computes its quantiles with :func:`summarize` over its values).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motiontrans.dataset.chunking import ChunkingConfig
from motiontrans.dataset.poses import (
    relative_states,
    state_from_pose,
    window_indices,
)
from motiontrans.dataset.schema import EMBODIMENTS, STATS_FEATURES, STATS_QUANTILES

FloatArray = NDArray[np.float64]


def quantile_key(q: float) -> str:
    """0.01 -> "q01", 0.5 -> "q50" (the LeRobot v3 naming)."""
    return f"q{round(q * 100):02d}"


def summarize(values: FloatArray, quantiles: Sequence[float] = STATS_QUANTILES) -> dict[str, Any]:
    """mean, std (population), min, max, count and quantiles of (M, D) values, per dimension."""
    values = np.asarray(values, dtype=np.float64)
    out: dict[str, Any] = {
        "count": int(values.shape[0]),
        "mean": values.mean(axis=0).tolist(),
        "std": values.std(axis=0).tolist(),
        "min": values.min(axis=0).tolist(),
        "max": values.max(axis=0).tolist(),
    }
    qs = np.quantile(values, list(quantiles), axis=0)
    for q, row in zip(quantiles, qs, strict=True):
        out[quantile_key(q)] = row.tolist()
    return out


def episode_feature_values(
    T: FloatArray, hand: FloatArray, chunking: ChunkingConfig
) -> dict[str, FloatArray]:
    """Valid (unpadded) values of every STATS_FEATURES entry for ONE episode, each (M, 15)."""
    n = len(T)
    frames = np.arange(n, dtype=np.int64)
    start = np.zeros(n, dtype=np.int64)
    end = np.full(n, n, dtype=np.int64)
    hist, hist_pad = window_indices(frames, start, end, chunking.history_offsets())
    act, act_pad = window_indices(frames, start, end, chunking.action_offsets())
    proprio_rel = relative_states(T, T[hist], hand[hist])
    action_rel = relative_states(T, T[act], hand[act])
    return {
        "state": state_from_pose(T, hand),
        "proprio_relative": proprio_rel[~hist_pad],
        "action_absolute": state_from_pose(T[act], hand[act])[~act_pad],
        "action_relative": action_rel[~act_pad],
    }


EpisodeSums = dict[str, dict[str, Any]]  # feature name -> count, sum, m2, min, max (15 each)


def episode_sums(T: FloatArray, hand: FloatArray, chunking: ChunkingConfig) -> EpisodeSums:
    """One episode's mergeable sums for every STATS_FEATURES entry with at least one value."""
    out: EpisodeSums = {}
    for name, values in episode_feature_values(T, hand, chunking).items():
        if not len(values):
            continue
        total = values.sum(axis=0)
        mean = total / len(values)
        out[name] = {
            "count": len(values),
            "sum": total.tolist(),
            "m2": ((values - mean) ** 2).sum(axis=0).tolist(),
            "min": values.min(axis=0).tolist(),
            "max": values.max(axis=0).tolist(),
        }
    return out


def _merge(parts: Sequence[Mapping[str, Any]]) -> dict[str, Any]:
    counts = [int(p["count"]) for p in parts]
    n = sum(counts)
    sums = np.asarray([p["sum"] for p in parts], dtype=np.float64)
    mean = np.array([math.fsum(column) for column in sums.T]) / n
    local_mean = sums / np.asarray(counts, dtype=np.float64)[:, None]
    terms = (
        np.asarray([p["m2"] for p in parts], dtype=np.float64)
        + np.asarray(counts)[:, None] * (local_mean - mean) ** 2
    )
    m2 = np.array([math.fsum(column) for column in terms.T])
    return {
        "count": n,
        "mean": mean.tolist(),
        "std": np.sqrt(np.maximum(m2, 0.0) / n).tolist(),
        "min": np.min([p["min"] for p in parts], axis=0).tolist(),
        "max": np.max([p["max"] for p in parts], axis=0).tolist(),
    }


def merge_sums(episodes: Sequence[tuple[str, EpisodeSums]], chunking: ChunkingConfig) -> dict[str, Any]:
    """stats.json content from (embodiment, episode_sums) pairs: ``features[name][scope]`` for
    scope in unified + each embodiment present; the same for any order of ``episodes``."""
    features: dict[str, dict[str, Any]] = {}
    for name in STATS_FEATURES:
        features[name] = {}
        everyone = [sums[name] for _, sums in episodes if name in sums]
        if everyone:
            features[name]["unified"] = _merge(everyone)
        for e in EMBODIMENTS:
            parts = [sums[name] for emb, sums in episodes if emb == e and name in sums]
            if parts:
                features[name][e] = _merge(parts)
    return {
        "proprio_horizon": chunking.proprio_horizon,
        "action_horizon": chunking.action_horizon,
        "action_start": chunking.action_start,
        "merged_from": "per-episode sums (count, sum, m2, min, max)",
        "features": features,
        "descriptions": dict(STATS_FEATURES),
    }


def compute_stats(
    T: FloatArray,
    hand: FloatArray,
    episode_ends: NDArray[np.int64],
    episode_embodiments: Sequence[str],
    chunking: ChunkingConfig,
) -> dict[str, Any]:
    """stats.json content for concatenated episodes (what the shards store, for another selection
    or window): per-episode sums, merged."""
    parts: list[tuple[str, EpisodeSums]] = []
    start = 0
    for end, embodiment in zip(np.asarray(episode_ends).tolist(), episode_embodiments, strict=True):
        parts.append((embodiment, episode_sums(T[start:end], hand[start:end], chunking)))
        start = end
    return merge_sums(parts, chunking)


def stats_arrays(stats: Mapping[str, Any], feature: str, scope: str) -> dict[str, FloatArray]:
    """One feature/scope of stats.json as numpy arrays (keys mean, std, min, max)."""
    try:
        entry = stats["features"][feature][scope]
    except KeyError:
        raise KeyError(f"stats have no {feature!r} for scope {scope!r}") from None
    return {k: np.asarray(v, dtype=np.float64) for k, v in entry.items() if k != "count"}
