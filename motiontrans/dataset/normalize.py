"""Normalisers for proprio and actions, chosen by name (``LoaderConfig.normalizer``).

Every normaliser is a per-dimension affine map ``y = x * scale + offset`` with one row per
embodiment, so unified normalisation (one set of statistics over human + robot, the paper's
choice) and embodiment-dependent normalisation (the "ED-Norm" ablation) are the same code with
different rows.

- ``minmax`` (the reference implementation): [min, max] -> [-1, 1] for positions and hand joints;
  rot6d is left as is (already in [-1, 1]) unless ``normalize_rot6d``.
- ``zscore`` (what the paper's text says): (x - mean) / std; rot6d likewise left as is unless
  ``normalize_rot6d``.
- ``identity``: no change.
Dimensions with (almost) no spread (range or std < 1e-6, e.g. the current step's relative pose)
are only centred, never divided by ~0.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from motiontrans.dataset.schema import EMBODIMENTS, ROT6D_SLICE, STATE_DIM
from motiontrans.dataset.stats import stats_arrays
from motiontrans.registry import Registry

FloatArray = NDArray[np.float64]
_EPS = 1e-6

# name -> (stats arrays of one scope, normalize_rot6d) -> (scale, offset), each (15,)
NormalizerFn = Callable[[Mapping[str, FloatArray], bool], tuple[FloatArray, FloatArray]]
NORMALIZERS: Registry[NormalizerFn] = Registry("normalizer")


def _keep_rot6d(
    scale: FloatArray, offset: FloatArray, normalize_rot6d: bool
) -> tuple[FloatArray, FloatArray]:
    if not normalize_rot6d:
        scale[ROT6D_SLICE] = 1.0
        offset[ROT6D_SLICE] = 0.0
    return scale, offset


@NORMALIZERS.register("minmax")
def minmax(stats: Mapping[str, FloatArray], normalize_rot6d: bool) -> tuple[FloatArray, FloatArray]:
    lo, hi = stats["min"], stats["max"]
    span = hi - lo
    flat = span < _EPS
    scale = np.where(flat, 1.0, 2.0 / np.where(flat, 1.0, span))
    offset = np.where(flat, -(lo + hi) / 2.0, -1.0 - lo * scale)
    return _keep_rot6d(scale, offset, normalize_rot6d)


@NORMALIZERS.register("zscore")
def zscore(stats: Mapping[str, FloatArray], normalize_rot6d: bool) -> tuple[FloatArray, FloatArray]:
    mean, std = stats["mean"], stats["std"]
    flat = std < _EPS
    scale = np.where(flat, 1.0, 1.0 / np.where(flat, 1.0, std))
    offset = -mean * scale
    return _keep_rot6d(scale, offset, normalize_rot6d)


@NORMALIZERS.register("identity")
def identity(stats: Mapping[str, FloatArray], normalize_rot6d: bool) -> tuple[FloatArray, FloatArray]:
    return np.ones(STATE_DIM), np.zeros(STATE_DIM)


@dataclass(frozen=True)
class Affine:
    """Per-embodiment affine normaliser; rows follow ``schema.EMBODIMENTS``."""

    scale: FloatArray  # (n_embodiments, 15)
    offset: FloatArray

    def normalize(self, x: FloatArray, embodiment: NDArray[np.int64]) -> FloatArray:
        """x (B, S, 15) with embodiment codes (B,)."""
        return x * self.scale[embodiment][:, None, :] + self.offset[embodiment][:, None, :]

    def unnormalize(self, y: FloatArray, embodiment: NDArray[np.int64]) -> FloatArray:
        return (y - self.offset[embodiment][:, None, :]) / self.scale[embodiment][:, None, :]


def build_affine(
    stats: Mapping[str, Any], feature: str, *, normalizer: str, scope: str, normalize_rot6d: bool
) -> Affine:
    """``scope`` is "unified" (every row the same) or "per_embodiment" (each row its own stats;
    an embodiment absent from the stats falls back to the unified ones)."""
    fn = NORMALIZERS.get(normalizer)
    rows = []
    for embodiment in EMBODIMENTS:
        key = (
            embodiment
            if scope == "per_embodiment" and embodiment in stats["features"][feature]
            else "unified"
        )
        rows.append(fn(stats_arrays(stats, feature, key), normalize_rot6d))
    return Affine(scale=np.stack([r[0] for r in rows]), offset=np.stack([r[1] for r in rows]))
