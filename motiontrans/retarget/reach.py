"""Can the Franka put its hand base where the retargeted wrist pose says?

Each frame's hand base pose (camera frame) goes into the robot base frame through a camera
placement - for human sessions the nominal one of ``ReachabilityConfig`` (their real placement is
unknown), for robot sessions their recorded extrinsic - and ``FrankaKinematics.ik`` (pinocchio,
damped least squares, joint limits) tries to reach it, warm-started from the previous frame's
solution, with a few deterministic random restarts when that fails.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.retarget.config import ReachabilityConfig
from motiontrans.robots import params as P
from motiontrans.robots.kinematics import FrankaKinematics
from motiontrans.robots.portable import matmul


@dataclass(frozen=True)
class Reachability:
    reachable: np.ndarray  # (N,) bool
    q: FloatArray  # (N, 7) best IK solution per frame
    position_error: FloatArray  # (N,) m
    rotation_error: FloatArray  # (N,) rad

    @property
    def unreachable_share(self) -> float:
        return float(1.0 - self.reachable.mean()) if len(self.reachable) else 0.0


def check_reachability(
    T_camera_handbase: ArrayLike,
    T_base_camera: ArrayLike,
    config: ReachabilityConfig | None = None,
    kinematics: FrankaKinematics | None = None,
) -> Reachability:
    """IK for every frame's hand base pose (N, 4, 4) in the camera frame."""
    config = config or ReachabilityConfig()
    T_cam = np.asarray(T_camera_handbase, dtype=np.float64)
    targets = matmul(T_base_camera, T_cam)  # not `@` (dgemm: CPU-dependent bits)
    kin = kinematics or FrankaKinematics()
    N = len(targets)
    ok = np.zeros(N, dtype=bool)
    qs = np.zeros((N, 7))
    pos_err = np.zeros(N)
    rot_err = np.zeros(N)
    warm = kin.home.copy()
    for t in range(N):
        # First the warm start alone (cheap when it converges), then the restarts.
        res = kin.ik(
            targets[t],
            warm,
            P.HAND_BASE_FRAME,
            pos_tol=config.position_tolerance,
            rot_tol=config.rotation_tolerance,
            max_iters=config.max_iterations,
            restarts=0,
        )
        if not res.success and config.restarts > 0:
            res = kin.ik(
                targets[t],
                kin.home,
                P.HAND_BASE_FRAME,
                pos_tol=config.position_tolerance,
                rot_tol=config.rotation_tolerance,
                max_iters=config.max_iterations,
                restarts=config.restarts,
                seed=t,
            )
        ok[t], qs[t], pos_err[t], rot_err[t] = res.success, res.q, res.position_error, res.rotation_error
        if res.success:
            warm = res.q
    return Reachability(ok, qs, pos_err, rot_err)
