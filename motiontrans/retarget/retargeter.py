"""Human hand keypoints -> the 6 Inspire joints, one episode at a time.

:class:`HandRetargeter` ties together the Inspire model (pinocchio, from the generated URDF, mimic
joints folded), a retargeting method (``METHODS`` registry), the batched sequential solver and the
low-pass filter. Every call of :meth:`HandRetargeter.retarget` is one episode: the warm start begins
again at the initial guess and the filter state is fresh (the public MotionTrans code never reset
them between episodes).

The residual reported per frame is method-independent: the mean over the 5 fingertips of
``|scaling * (human tip - human wrist) - (robot tip - robot hand base)|`` (m), for the output joints
(after the low-pass filter) and for the raw solution.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.human.keypoints import MANO_TIPS
from motiontrans.retarget.chain import HandChain
from motiontrans.retarget.config import MethodConfig, SolverConfig
from motiontrans.retarget.methods import RetargetMethod, build_method
from motiontrans.retarget.solver import SequenceSolver, SolveStats, low_pass
from motiontrans.robots import params as P
from motiontrans.robots.urdf import inspire_hand_urdf


@dataclass(frozen=True)
class HandRetargetResult:
    q: FloatArray  # (N, 6) output joints (filtered), canonical HAND_JOINT_ORDER, rad
    q_raw: FloatArray  # (N, 6) the optimiser's solution before the low-pass filter
    residual: FloatArray  # (N,) mean fingertip-vector residual of q (m)
    residual_raw: FloatArray  # (N,) the same for q_raw
    stats: SolveStats


class HandRetargeter:
    """Retargets MANO keypoints given in the robot hand base frame onto the Inspire hand."""

    def __init__(
        self,
        method: MethodConfig | None = None,
        solver: SolverConfig | None = None,
        urdf: str | None = None,
    ) -> None:
        method = method or MethodConfig()
        solver = solver or SolverConfig()
        self.method_config = method
        self.method: RetargetMethod = build_method(method)
        frames = self.method.frames
        if frames[:6] != (P.HAND_BASE_FRAME, *P.FINGERTIP_FRAMES):
            raise ValueError(
                "a retargeting method's frames must start with the hand base and the 5 fingertips"
            )
        self.model = pin.buildModelFromXML(urdf or inspire_hand_urdf(), mimic=True)
        self.chain = HandChain(self.model, P.HAND_JOINT_NAMES, frames)
        self.solver = SequenceSolver(
            self.chain,
            self.method.origin,
            self.method.task,
            method.huber_delta,
            method.regularization,
            solver,
        )

    @property
    def lower(self) -> FloatArray:
        return self.chain.lower

    @property
    def upper(self) -> FloatArray:
        return self.chain.upper

    def fingertip_vectors(self, q: ArrayLike) -> FloatArray:
        """(N, 5, 3) robot hand base -> fingertip vectors (thumb..pinky) for joints (N, 6)."""
        pos = self.chain.positions(q)
        return pos[:, 1:6] - pos[:, :1]

    def human_vectors(self, keypoints: ArrayLike) -> FloatArray:
        """(N, 5, 3) scaled human wrist -> fingertip vectors."""
        kp = np.asarray(keypoints, dtype=np.float64)
        return self.method_config.scaling * (kp[:, list(MANO_TIPS)] - kp[:, :1])

    def fingertip_residual(self, keypoints: ArrayLike, q: ArrayLike) -> FloatArray:
        """(N,) mean fingertip-vector distance (m) between the scaled human hand and joints q."""
        diff = self.fingertip_vectors(q) - self.human_vectors(keypoints)
        return np.linalg.norm(diff, axis=-1).mean(axis=-1)

    def solve(self, keypoints: ArrayLike) -> tuple[FloatArray, SolveStats]:
        """The optimiser's raw solution (N, 6) for one episode (no filter)."""
        targets = self.method.targets(np.asarray(keypoints, dtype=np.float64))
        return self.solver.solve(targets.y, targets.weights)

    def retarget(self, keypoints: ArrayLike) -> HandRetargetResult:
        """One episode of MANO keypoints (N, 21, 3) in the hand base frame -> joints and residuals."""
        kp = np.asarray(keypoints, dtype=np.float64)
        q_raw, stats = self.solve(kp)
        q = low_pass(q_raw, self.method_config.low_pass_alpha)
        return HandRetargetResult(
            q=q,
            q_raw=q_raw,
            residual=self.fingertip_residual(kp, q) if len(kp) else np.zeros(0),
            residual_raw=self.fingertip_residual(kp, q_raw) if len(kp) else np.zeros(0),
            stats=stats,
        )
