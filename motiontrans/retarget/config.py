"""Configuration of the retarget stage (params section ``retarget``), as frozen dataclasses.

Defaults follow the public MotionTrans setup (REFERENCE 2): vector retargeting of the 5 hand-base ->
fingertip vectors, scaling 1.1, Huber delta 0.02 m, regularisation 4e-3 towards the previous frame
(dex-retargeting's ``normal_delta``), low-pass alpha 0.1 - with the filter and the warm start
**reset at every episode** (the public code never reset them, a bug this project avoids).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from motiontrans.config import added_field
from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import norm
from motiontrans.workspace import ROBOT_BASE_POS, WORKSPACE_CENTER


@dataclass(frozen=True)
class DexPilotConfig:
    """DexPilot-style fingertip-pair terms (dex-retargeting's defaults)."""

    project_dist: float = 0.03  # a thumb-finger pair closer than this (human) starts a pinch
    escape_dist: float = 0.05  # ... and one farther than this ends it (hysteresis)
    eta1: float = 1e-4  # projected thumb-finger distance (m)
    eta2: float = 0.03  # projected finger-finger distance (m)
    thumb_pair_weight: float = 200.0  # weight of a projected thumb-finger pair
    finger_pair_weight: float = 400.0  # weight of a projected finger-finger pair

    def __post_init__(self) -> None:
        if not 0.0 < self.project_dist <= self.escape_dist:
            raise ValueError("dexpilot: need 0 < project_dist <= escape_dist")


@dataclass(frozen=True)
class MethodConfig:
    """Which retargeting method (``motiontrans.retarget.methods.METHODS``) and its objective."""

    name: str = "vector"  # vector | dexpilot | position
    scaling: float = 1.1  # human -> robot size factor on every target vector/position
    huber_delta: float = 0.02  # m; SmoothL1 beta of each vector's distance
    regularization: float = 4e-3  # weight of ||q - q_previous||^2
    low_pass_alpha: float = 0.1  # y += alpha (x - y), 1 = no filter; reset per episode
    dexpilot: DexPilotConfig = field(default_factory=DexPilotConfig)
    # The operator's rest hand (the fingers' median over the episode's first this many seconds)
    # becomes the robot's open hand (motiontrans.retarget.openhand); 0: off, the retargeted angles
    # as they are (upstream). Off, a relaxed human hand retargets to closure 0.43 and the replayed
    # robot never releases what it carries (issue 25).
    open_at_rest_s: float = added_field(0.3)

    def __post_init__(self) -> None:
        if not (self.open_at_rest_s >= 0.0 and math.isfinite(self.open_at_rest_s)):
            raise ValueError("method: open_at_rest_s must be a finite number >= 0")
        if self.scaling <= 0 or self.huber_delta <= 0 or self.regularization < 0:
            raise ValueError("method: scaling and huber_delta must be > 0, regularization >= 0")
        if not 0.0 < self.low_pass_alpha <= 1.0:
            raise ValueError("method: low_pass_alpha must be in (0, 1]")


@dataclass(frozen=True)
class SolverConfig:
    """The batched Gauss-Newton solver (see ``motiontrans.retarget.solver``)."""

    # "parallel": all frames at once (Jacobi sweeps, then Newton on the whole trajectory);
    # "sequential": frame after frame, warm-started (the reference; slow, same result).
    schedule: Literal["parallel", "sequential"] = "parallel"
    tolerance: float = 1e-8  # rad: converged when no frame's Gauss-Newton step is larger
    newton_switch: float = 0.3  # rad: Jacobi sweeps until every step is below this, then Newton
    max_sweeps: int = 60  # Jacobi sweeps at most
    max_newton: int = 12  # trajectory-Newton steps at most
    max_iterations: int = 100  # per frame, sequential schedule
    line_search: int = 8  # step halvings at most (Jacobi and sequential)
    initial: Literal["mid", "open"] = "mid"  # warm start of the first frame (dex-retargeting: mid)

    def __post_init__(self) -> None:
        if self.tolerance <= 0 or self.newton_switch < self.tolerance:
            raise ValueError("solver: need 0 < tolerance <= newton_switch")


# Nominal camera placement in the robot base frame for human sessions (their real one is unknown):
# the robot's egocentric camera sits where a seated user's eyes are in the simulated collection
# worlds (motiontrans.workspace: user at -x looking along +x at the workspace centre, Franka base at
# ROBOT_BASE_POS on the table): 0.43 m above the table, 0.4 m behind the workspace centre.
NOMINAL_CAMERA_EYE_WORLD: tuple[float, float, float] = (WORKSPACE_CENTER[0] - 0.4, 0.0, 0.43)


def _to_base(p: tuple[float, float, float]) -> tuple[float, float, float]:
    return (p[0] - ROBOT_BASE_POS[0], p[1] - ROBOT_BASE_POS[1], p[2] - ROBOT_BASE_POS[2])


@dataclass(frozen=True)
class ReachabilityConfig:
    """Franka IK (``FrankaKinematics.ik``, damped least squares) on every retargeted wrist pose."""

    enabled: bool = True
    # Human sessions: nominal camera pose in the robot base frame, looking from ``camera_eye`` at
    # ``camera_target`` (OpenCV optical axes, world z up, no roll). Robot sessions use their own
    # recorded extrinsic and are reachable by construction.
    camera_eye: tuple[float, float, float] = _to_base(NOMINAL_CAMERA_EYE_WORLD)
    camera_target: tuple[float, float, float] = _to_base(WORKSPACE_CENTER)
    position_tolerance: float = 2e-3  # m
    rotation_tolerance: float = math.radians(2.0)  # rad
    max_iterations: int = 60  # per attempt
    restarts: int = 2  # random restarts when the warm start fails (deterministic seeds)

    def T_base_camera(self) -> FloatArray:  # noqa: N802 (the project's T_a_b naming)
        return look_at_base_camera(self.camera_eye, self.camera_target)


def look_at_base_camera(eye: tuple[float, float, float], target: tuple[float, float, float]) -> FloatArray:
    """T_base_camera (OpenCV optical: x right, y down, z forward) looking from eye at target, z up."""
    e, t = np.asarray(eye, dtype=np.float64), np.asarray(target, dtype=np.float64)
    z = t - e
    z /= norm(z)  # portable: np.linalg.norm of a vector is OpenBLAS's ddot
    x = np.cross(z, np.array([0.0, 0.0, 1.0]))
    if norm(x) < 1e-9:
        raise ValueError("nominal camera looks straight up or down; give a tilted target")
    x /= norm(x)
    y = np.cross(z, x)
    T = np.eye(4)
    T[:3, :3] = np.stack([x, y, z], axis=1)
    T[:3, 3] = e
    return T


# The avatar's estimate (``python -m motiontrans.retarget.alignment``, rounded to 0.01 deg): the
# stabilised wrist frame's hand base is rolled ~11 deg about the finger axis against the true palm.
AVATAR_ALIGNMENT_ROTVEC_DEG: tuple[float, float, float] = (0.44, 1.25, 11.32)


@dataclass(frozen=True)
class AlignmentConfig:
    """The fixed human -> robot hand alignment (``motiontrans.retarget.alignment``): human hand base
    = stabilised wrist frame @ mounting @ R(``rotvec_deg``), a rotation vector in degrees in the
    robot hand base frame. ``enabled: false`` (or a zero vector) is upstream's rule, the ablation."""

    enabled: bool = True
    rotvec_deg: tuple[float, float, float] = AVATAR_ALIGNMENT_ROTVEC_DEG
    # Which point of the hand the fixed transform aligns (motiontrans.retarget.placement): "wrist"
    # puts the robot hand base on the human wrist (upstream); "grasp_centre" shifts it so the
    # Inspire hand's grasp centre lands on the operator's (scaled to their hand size), which with
    # the wrists aligned sits 4.3 cm further along the fingers and grasps beyond the object.
    # Default by measurement (issue 25, replay of 38 human episodes, embedded default + 29 more):
    # wrist 11/38 successes, grasp_centre share 1.0 17/38, share 0.5 17/38 (a tie: 1.0, the geometry).
    placement: Literal["wrist", "grasp_centre"] = added_field("grasp_centre")
    # The share of that shift applied (1: the centres meet); only with placement grasp_centre.
    placement_share: float = added_field(1.0)

    def __post_init__(self) -> None:
        if self.placement not in ("wrist", "grasp_centre"):
            raise ValueError("alignment: placement must be wrist or grasp_centre")
        if not (0.0 <= self.placement_share <= 1.5 and math.isfinite(self.placement_share)):
            raise ValueError("alignment: placement_share must be in [0, 1.5]")
        if len(self.rotvec_deg) != 3 or not all(math.isfinite(float(v)) for v in self.rotvec_deg):
            raise ValueError("alignment: rotvec_deg must be 3 finite numbers (degrees)")
        if math.hypot(*(float(v) for v in self.rotvec_deg)) > 90.0:
            raise ValueError("alignment: a rotation of more than 90 deg is not an alignment")

    def rotation(self) -> FloatArray:
        """The 3x3 rotation applied (identity when disabled)."""
        if not self.enabled:
            return np.eye(3)
        from scipy.spatial.transform import Rotation

        rotvec = np.radians(np.asarray(self.rotvec_deg, dtype=np.float64))
        return np.asarray(Rotation.from_rotvec(rotvec).as_matrix())


@dataclass(frozen=True)
class RetargetConfig:
    """Params section ``retarget``."""

    method: MethodConfig = field(default_factory=MethodConfig)
    solver: SolverConfig = field(default_factory=SolverConfig)
    reachability: ReachabilityConfig = field(default_factory=ReachabilityConfig)
    alignment: AlignmentConfig = field(default_factory=AlignmentConfig)
    # Human sessions whose calibration did not pass its quality limits are rejected unless allowed.
    allow_failed_calibration: bool = False
