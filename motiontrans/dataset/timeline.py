"""Slowdown and resampling onto the policy's uniform time grid.

Time mapping (one formula for both embodiments). A session's samples carry raw device times
``t_ns`` (human: camera frames at about 30 Hz; robot: about 20 Hz). With slowdown factor ``s``
(human default 2.25, robot 1) and policy rate ``fps`` (default 10):

    policy time of raw time t:      tau(t) = s * (t - t_0)               (t_0 = first sample)
    policy step k sits at:          tau_k  = k / fps,   k = 0 .. K - 1
    so step k samples raw time:     t_k    = t_0 + k / (s * fps)
    number of steps:                K      = floor(s * fps * (t_last - t_0) + 1e-6) + 1

so a human step is 1 / 22.5 s = 44.4 ms of raw motion (1.5 raw 30 Hz frames, about 0.75 of the
raw frames are kept) and a robot step is 100 ms (every second raw 20 Hz frame). The step's
timestamp in the dataset is ``k / fps``; the sampled raw time, rounded to the nanosecond, is kept as
``source_t_ns``. The 1e-6 guard (in steps: 100 ns of policy time at 10 fps) keeps a last step that
falls on ``t_last`` up to float and nanosecond rounding; such a step samples ``t_last`` itself
(queries are clamped to the recorded range).

Values at ``t_k``: positions and hand joints by linear interpolation between the raw samples around
it, rotations by SLERP (shortest arc), images and per-sample flags (reachable, residual) from the
nearest raw sample (ties go to the earlier one). Slowing down then resampling is one map, so it is
done in one pass: interpolating onto the slowed fine grid first and then resampling would
interpolate twice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from motiontrans.geometry import interpolate_poses, matrix_to_pos_quat, pose_matrix

# Slack (in steps) when counting grid points, so float error never drops a step that is on the grid.
_GRID_EPS = 1e-6


@dataclass(frozen=True)
class Resampled:
    """One episode on the policy grid; every array has K rows."""

    timestamp: NDArray[np.float64]  # k / fps, seconds
    source_t_ns: NDArray[np.int64]  # raw device time sampled by step k
    position: NDArray[np.float64]  # (K, 3)
    quat_xyzw: NDArray[np.float64]  # (K, 4), w >= 0
    hand: NDArray[np.float64]  # (K, 6)
    nearest_sample: NDArray[np.int64]  # row of the raw sample nearest to t_k

    def __len__(self) -> int:
        return len(self.timestamp)


def grid_size(duration_ns: int, fps: float, slowdown: float) -> int:
    """Number of policy steps K covering ``duration_ns`` of raw time (see module docstring)."""
    if duration_ns < 0:
        raise ValueError("duration must be non-negative")
    return int(np.floor(slowdown * fps * duration_ns / 1e9 + _GRID_EPS)) + 1


def raw_offsets_s(n_steps: int, fps: float, slowdown: float) -> NDArray[np.float64]:
    """Raw time since the first sample, in seconds, that each policy step samples: k / (s * fps)."""
    return np.arange(n_steps, dtype=np.float64) / (slowdown * fps)


def nearest_index(times_ns: NDArray[np.int64], query_ns: NDArray[np.float64]) -> NDArray[np.int64]:
    """Index of the sample nearest to each query time; ties go to the earlier sample."""
    times = np.asarray(times_ns, dtype=np.float64)
    query = np.asarray(query_ns, dtype=np.float64)
    right = np.clip(np.searchsorted(times, query, side="left"), 1, max(len(times) - 1, 1))
    if len(times) == 1:
        return np.zeros(len(query), dtype=np.int64)
    left = right - 1
    pick_right = (times[right] - query) < (query - times[left])
    return np.where(pick_right, right, left).astype(np.int64)


def resample(
    t_ns: NDArray[np.int64],
    position: NDArray[np.float64],
    quat_xyzw: NDArray[np.float64],
    hand: NDArray[np.float64],
    *,
    fps: float,
    slowdown: float,
) -> Resampled:
    """Slow an episode down by ``slowdown`` and sample it at ``fps`` (see module docstring).

    ``t_ns`` must be strictly increasing (the caller validates and names the session).
    """
    t_ns = np.asarray(t_ns, dtype=np.int64)
    if len(t_ns) == 0:
        raise ValueError("empty episode")
    if np.any(np.diff(t_ns) <= 0):
        raise ValueError("timestamps are not strictly increasing")
    if fps <= 0 or slowdown <= 0:
        raise ValueError("fps and slowdown must be positive")
    n_steps = grid_size(int(t_ns[-1] - t_ns[0]), fps, slowdown)
    # Work in seconds since the first sample: float64 is exact for ns offsets below 2^53 ns.
    rel_s = (t_ns - t_ns[0]).astype(np.float64) / 1e9
    query_s = raw_offsets_s(n_steps, fps, slowdown)
    poses = pose_matrix(position, quat_xyzw)
    out = interpolate_poses(rel_s, poses, query_s)
    pos, quat = matrix_to_pos_quat(out)
    quat = np.where(quat[:, 3:4] < 0, -quat, quat)  # canonical sign: w >= 0
    hand = np.asarray(hand, dtype=np.float64)
    hand_out = np.stack([np.interp(query_s, rel_s, hand[:, j]) for j in range(hand.shape[1])], axis=1)
    source_t_ns = t_ns[0] + np.rint(query_s * 1e9).astype(np.int64)
    return Resampled(
        timestamp=np.arange(n_steps, dtype=np.float64) / fps,
        source_t_ns=source_t_ns,
        position=pos,
        quat_xyzw=quat,
        hand=hand_out,
        nearest_sample=nearest_index(t_ns, t_ns[0] + query_s * 1e9),
    )
