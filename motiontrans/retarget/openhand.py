"""The operator's hand at rest is the robot's open hand: a per-episode zero of the four fingers.

Vector retargeting matches fingertip vectors, and the Inspire's four fingers are nearly equal in
length (hand base -> tip 0.208-0.217 m open) while a human's are not (the avatar's little finger is
0.147 m, x 1.1 = 0.162 m). A relaxed human hand (fingers slightly flexed, the pose every
demonstration starts and ends in) therefore retargets to a curled robot hand: on the default avatar
pinky 0.97, ring 0.58, middle 0.45, index 0.54 rad, a grasp-rule closure of 0.43 - above the
simulator's close threshold (0.3) and far above its release threshold (0.2). Replayed on the robot,
the hand never lets go of a carried object (issue 25: 0 releases in every pick-place replay), and
it starts the approach "closed".

The correction is a calibration in joint space, the way a teleoperation rig zeroes the hand on the
operator's rest pose: the fingers' retargeted angles at the start of the episode (the operator's
rest hand, before the reach) become the robot's open hand (0), and the range above is stretched
linearly so that the fully curled limit stays where it is:
``q' = clip((q - q_rest) * upper / (upper - q_rest), 0, upper)``. Poses more open than the rest hand
(a wide pre-grasp) stay open (0). The thumb's two joints are left as retargeted: the grasp rule reads
the four fingers, and the thumb's opposition is what makes a grasp.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.robots import params as P

# The four fingers in the canonical order (pinky, ring, middle, index); the thumb is not re-zeroed.
FINGERS = slice(0, 4)


def rest_reference(q: ArrayLike, t_ns: ArrayLike, window_s: float) -> FloatArray:
    """(4,) the fingers' rest angles: the per-joint median of ``q`` (N, 6) over the episode's first
    ``window_s`` seconds (at least its first frame)."""
    q = np.asarray(q, dtype=np.float64)
    t = np.asarray(t_ns, dtype=np.int64)
    if len(q) == 0:
        return np.zeros(4)
    n = max(1, int(np.searchsorted(t - t[0], round(window_s * 1e9), side="right")))
    return np.asarray(np.median(q[:n, FINGERS], axis=0), dtype=np.float64)


def open_at_rest(q: ArrayLike, rest: ArrayLike) -> FloatArray:
    """``q`` (N, 6) with the four fingers re-zeroed on ``rest`` (4,) (see the module docstring)."""
    out = np.array(q, dtype=np.float64, copy=True)
    if len(out) == 0:
        return out
    upper = np.asarray(P.HAND_JOINT_UPPER[FINGERS], dtype=np.float64)
    lower = np.asarray(P.HAND_JOINT_LOWER[FINGERS], dtype=np.float64)
    # a rest hand at (or past) the curled limit leaves no range to stretch: keep a sliver of it
    r = np.clip(np.asarray(rest, dtype=np.float64), lower, upper - 1e-3)
    out[:, FINGERS] = np.clip((out[:, FINGERS] - r) * (upper / (upper - r)), lower, upper)
    return out
