"""Embodiment-neutral motion plans and their smooth interpolation.

A task's scripted demonstrator writes a plan as a list of :class:`Waypoint`: where a *hand frame*
should be (world pose), what the hand should do (:class:`HandPose`), and how long the move takes at
**robot** (teleoperation) pace. Each embodiment turns a plan into its own wrist poses and joint
values (:class:`Trajectory`); the human executor plays it about 2.25x faster.

Hand frames (the same meaning for robot and human hands):

- ``"grasp"`` (G): origin at the centre of the region a power/pinch grasp encloses; +x along the
  fingers (wrist -> fingertips), +z out of the palm (towards a grasped object), y = z x x.
- ``"tip"``: origin at the index fingertip of the pointing hand, axes as G (used for pressing).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import compose, dot, norm

FRAMES = ("grasp", "tip")
HAND_KINDS = ("open", "grasp", "point", "flat", "wrap")


@dataclass(frozen=True)
class HandPose:
    """``kind`` in HAND_KINDS; ``amount`` in [0, 1] (0 = open/extended, 1 = fully closed).

    ``"wrap"`` is the first half of a thumb-last grasp: the fingers close by ``amount`` while the
    thumb stays back beside the index; the ``"grasp"`` of the same amount that follows brings the
    thumb in. A thumb swung into opposition before the fingers hold a light object pushes it over.
    """

    kind: str = "open"
    amount: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in HAND_KINDS:
            raise ValueError(f"unknown hand pose kind {self.kind!r}")
        if not 0.0 <= self.amount <= 1.0:
            raise ValueError(f"hand amount must be in [0, 1], got {self.amount}")


OPEN = HandPose("open", 0.0)


@dataclass(frozen=True)
class Waypoint:
    """Reach ``T_world_frame`` with ``hand`` in ``duration`` robot-seconds, then ``hold`` seconds.

    ``width`` is the size across the grasp of the object being grasped or held (0: none); an
    embodiment may move its grasp frame with it (a small object is pinched further from the palm).
    ``event`` is what the hand does to ``prop`` once the waypoint is reached (``"attach"`` or
    ``"release"``) and ``joints``/``prop_poses`` are the articulated props' joint values and the
    free props' world poses the motion should have produced by then. The robot ignores all three
    (physics and the grasp assist decide); the kinematic human executor plays them.
    """

    T_world_frame: FloatArray
    hand: HandPose
    duration: float
    label: str
    frame: str = "grasp"
    hold: float = 0.0
    width: float = 0.0
    event: str = ""
    prop: str = ""
    joints: Mapping[str, float] = field(default_factory=dict)
    prop_poses: Mapping[str, FloatArray] = field(default_factory=dict)


def grasp_rotation(yaw: float, pitch: float = 0.0, roll: float = 0.0) -> FloatArray:
    """R_world_G for a palm-down hand: fingers along ``yaw`` in the table plane, tilted down by
    ``pitch`` (rad), rolled about the finger axis by ``roll``."""
    down = np.diag([1.0, -1.0, -1.0])  # G x = world x, G z = world -z (palm facing the table)
    return compose(
        Rotation.from_euler("z", yaw).as_matrix(),
        Rotation.from_euler("y", pitch).as_matrix(),
        Rotation.from_euler("x", roll).as_matrix(),
        down,
    )


def pose(R: FloatArray, p: Sequence[float] | FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def min_jerk(s: FloatArray | float) -> FloatArray | float:
    """Minimum-jerk time scaling on [0, 1] (zero velocity and acceleration at both ends)."""
    s = np.clip(s, 0.0, 1.0)
    return np.clip(s**3 * (10.0 - 15.0 * s + 6.0 * s**2), 0.0, 1.0)


def travel_time(p0: ArrayLike, p1: ArrayLike, speed: float, minimum: float) -> float:
    return max(minimum, norm(np.asarray(p1) - np.asarray(p0)) / speed)


@dataclass(frozen=True)
class Keyframe:
    t: float
    T_world_wrist: FloatArray
    hand_q: FloatArray
    label: str
    waypoint: Waypoint | None = None


def quat_slerp(q0: FloatArray, q1: FloatArray, s: float) -> FloatArray:
    """Spherical interpolation of unit xyzw quaternions (shortest path)."""
    d = dot(q0, q1)
    if d < 0.0:
        q1, d = -q1, -d
    if d > 0.9995:
        q = q0 + s * (q1 - q0)
        return q / norm(q)
    theta = math.acos(min(d, 1.0))
    sin = math.sin(theta)
    return (math.sin((1.0 - s) * theta) * q0 + math.sin(s * theta) * q1) / sin


def quat_to_matrix(q: FloatArray) -> FloatArray:
    x, y, z, w = q
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


class Trajectory:
    """Piecewise minimum-jerk interpolation between keyframes (positions linear, rotations SLERP,
    joints linear, all with the same time scaling)."""

    def __init__(self, keyframes: Sequence[Keyframe]) -> None:
        if len(keyframes) < 2:
            raise ValueError("a trajectory needs at least two keyframes")
        times = np.array([k.t for k in keyframes])
        if np.any(np.diff(times) < 0):
            raise ValueError("keyframe times must not decrease")
        self.keyframes = tuple(keyframes)
        self.times = times
        self.duration = float(times[-1])
        self._quats = Rotation.from_matrix(np.stack([k.T_world_wrist[:3, :3] for k in keyframes])).as_quat()

    def segment(self, t: float) -> int:
        i = int(np.searchsorted(self.times, t, side="right")) - 1
        return min(max(i, 0), len(self.keyframes) - 2)

    def progress(self, t: float) -> tuple[int, float]:
        """(segment index, min-jerk progress in [0, 1]) at ``t``."""
        t = min(max(t, 0.0), self.duration)
        i = self.segment(t)
        span = self.times[i + 1] - self.times[i]
        return i, float(min_jerk((t - self.times[i]) / span)) if span > 0 else 1.0

    def label(self, t: float) -> str:
        """Label of the waypoint being approached at ``t``."""
        return self.keyframes[self.segment(t) + 1].label

    def sample(self, t: float) -> tuple[FloatArray, FloatArray]:
        """(T_world_wrist 4x4, hand_q) at time ``t`` (clamped to the ends)."""
        i, s = self.progress(t)
        a, b = self.keyframes[i], self.keyframes[i + 1]
        T = np.eye(4)
        T[:3, 3] = (1.0 - s) * a.T_world_wrist[:3, 3] + s * b.T_world_wrist[:3, 3]
        T[:3, :3] = quat_to_matrix(quat_slerp(self._quats[i], self._quats[i + 1], s))
        q = (1.0 - s) * a.hand_q + s * b.hand_q
        return T, q


def build_trajectory(
    plan: Sequence[Waypoint],
    start_wrist: FloatArray,
    start_hand: FloatArray,
    wrist_of: Callable[[Waypoint], FloatArray],
    hand_of: Callable[[HandPose], FloatArray],
    time_scale: float = 1.0,
    duration_jitter: Callable[[int], float] | None = None,
    lead_in: float = 0.5,
) -> Trajectory:
    """Keyframes for a plan: start, then each waypoint (and its hold) in embodiment terms.

    ``time_scale`` multiplies every duration (1 for the robot, 1/2.25 for humans);
    ``duration_jitter(i)`` multiplies waypoint i's duration (natural variability).
    """
    keys = [
        Keyframe(
            0.0, np.asarray(start_wrist, dtype=np.float64), np.asarray(start_hand, dtype=np.float64), "start"
        )
    ]
    t = lead_in * time_scale
    keys.append(Keyframe(t, keys[0].T_world_wrist, keys[0].hand_q, "start"))
    for i, wp in enumerate(plan):
        factor = duration_jitter(i) if duration_jitter is not None else 1.0
        t += max(wp.duration * time_scale * factor, 1e-3)
        wrist, hand = wrist_of(wp), hand_of(wp.hand)
        keys.append(Keyframe(t, wrist, hand, wp.label, wp))
        if wp.hold > 0.0:
            t += wp.hold * time_scale * factor
            keys.append(Keyframe(t, wrist, hand, wp.label))
    return Trajectory(keys)


def yaw_of(R: FloatArray) -> float:
    """Heading of a frame's x axis in the table plane."""
    return math.atan2(R[1, 0], R[0, 0])
