"""Kinematics of the Inspire hand and the Franka arm (pinocchio), from the generated URDFs.

- ``InspireHandKinematics``: fingertip positions and Jacobians in the **hand base frame** for
  canonical-order hand joints q (6,) = (pinky, ring, middle, index, thumb_bend, thumb_rotation).
  Mimic joints are folded by pinocchio (``buildModelFromXML(..., mimic=True)``), so Jacobian
  columns are d(tip)/d(actuated joint), mimic chain rule included. Fingertips are ordered
  thumb, index, middle, ring, pinky (``params.FINGERTIP_ORDER``).
- ``FrankaKinematics``: flange / hand base poses in the arm base frame (``panda_link0``) for the 7
  arm joints, and damped-least-squares IK with joint limits.
- ``FrankaInspireKinematics``: both together (fingertips in the arm base frame).

Each object keeps its own pinocchio ``Data`` (not thread-safe: one object per thread).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.robots import params as P
from motiontrans.robots.portable import dot, gram, matmul, norm, solve_spd
from motiontrans.robots.urdf import franka_inspire_urdf, franka_urdf, inspire_hand_urdf

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _index_maps(model: pin.Model, names: tuple[str, ...]) -> tuple[np.ndarray, np.ndarray]:
    """idx_q and idx_v of named 1-dof joints in a pinocchio model."""
    ids = [model.getJointId(n) for n in names]
    missing = [n for n, i in zip(names, ids, strict=True) if i >= model.njoints]
    if missing:
        raise KeyError(f"joints not in the model: {missing}")
    return (
        np.array([model.joints[i].idx_q for i in ids], dtype=np.intp),
        np.array([model.joints[i].idx_v for i in ids], dtype=np.intp),
    )


class InspireHandKinematics:
    """Fingertip FK and Jacobians of the Inspire hand in its base frame."""

    def __init__(self, urdf: str | None = None) -> None:
        self.model = pin.buildModelFromXML(urdf or inspire_hand_urdf(), mimic=True)
        if self.model.nq != 6 or self.model.nv != 6:
            raise ValueError(f"expected a 6-dof hand after folding mimics, got nq={self.model.nq}")
        self.data = self.model.createData()
        self._iq, self._iv = _index_maps(self.model, P.HAND_JOINT_NAMES)
        self.tip_frame_ids: tuple[int, ...] = tuple(self.model.getFrameId(n) for n in P.FINGERTIP_FRAMES)
        self.lower = np.array(P.HAND_JOINT_LOWER)
        self.upper = np.array(P.HAND_JOINT_UPPER)
        self._qp = np.zeros(6)

    def _pin_q(self, q: ArrayLike) -> FloatArray:
        qp = self._qp
        qp[self._iq] = np.asarray(q, dtype=np.float64).reshape(6)
        return qp

    def fingertip_positions(self, q: ArrayLike) -> FloatArray:
        """(5, 3) fingertips (thumb..pinky) in the hand base frame."""
        pin.forwardKinematics(self.model, self.data, self._pin_q(q))
        out = np.empty((5, 3))
        for k, fid in enumerate(self.tip_frame_ids):
            out[k] = pin.updateFramePlacement(self.model, self.data, fid).translation
        return out

    def fingertip_positions_batch(self, Q: ArrayLike) -> FloatArray:
        """(N, 5, 3) fingertips for N joint vectors (N, 6)."""
        Q = np.asarray(Q, dtype=np.float64).reshape(-1, 6)
        return np.stack([self.fingertip_positions(q) for q in Q]) if len(Q) else np.zeros((0, 5, 3))

    def fingertip_jacobians(self, q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """Fingertips (5, 3) and their position Jacobians (5, 3, 6) w.r.t. canonical-order q,
        in hand base axes."""
        model, data = self.model, self.data
        pin.computeJointJacobians(model, data, self._pin_q(q))
        pos = np.empty((5, 3))
        J = np.empty((5, 3, 6))
        for k, fid in enumerate(self.tip_frame_ids):
            pos[k] = pin.updateFramePlacement(model, data, fid).translation
            J[k] = pin.getFrameJacobian(model, data, fid, _LWA)[:3, self._iv]
        return pos, J

    def frame_pose(self, q: ArrayLike, frame: str) -> FloatArray:
        """4x4 pose of any named frame (link, joint, fingertip) in the hand base frame."""
        pin.forwardKinematics(self.model, self.data, self._pin_q(q))
        return pin.updateFramePlacement(self.model, self.data, self.model.getFrameId(frame)).homogeneous

    def clip(self, q: ArrayLike) -> FloatArray:
        return np.clip(np.asarray(q, dtype=np.float64), self.lower, self.upper)


@dataclass(frozen=True)
class IKResult:
    q: FloatArray  # (7,) within the joint limits
    success: bool
    position_error: float  # m
    rotation_error: float  # rad
    iterations: int  # over all restarts

    def __iter__(self):
        """Unpack as ``q, success, position_error, rotation_error = arm.ik(T)``."""
        return iter((self.q, self.success, self.position_error, self.rotation_error))


class FrankaKinematics:
    """Arm FK (``panda_flange``, ``hand_base``) in the ``panda_link0`` frame and DLS IK."""

    FRAMES = (P.FLANGE_FRAME, P.HAND_BASE_FRAME)

    def __init__(self, urdf: str | None = None) -> None:
        self.model = pin.buildModelFromXML(urdf or franka_urdf())
        self.data = self.model.createData()
        self._iq, self._iv = _index_maps(self.model, P.PANDA_JOINT_NAMES)
        if not (np.array_equal(self._iq, np.arange(7)) and self.model.nq == 7):
            raise ValueError("expected the 7 arm joints as the model's whole configuration")
        self.frame_ids = {n: self.model.getFrameId(n) for n in self.FRAMES}
        self.lower = np.array(P.PANDA_JOINT_LOWER)
        self.upper = np.array(P.PANDA_JOINT_UPPER)
        self.home = np.array(P.PANDA_HOME_Q)

    def fk(self, q: ArrayLike, frame: str = P.HAND_BASE_FRAME) -> FloatArray:
        """4x4 pose of ``frame`` (``panda_flange`` or ``hand_base``, or any model frame)."""
        q = np.asarray(q, dtype=np.float64).reshape(7)
        fid = self.frame_ids.get(frame)
        if fid is None:
            fid = self.model.getFrameId(frame)
        pin.forwardKinematics(self.model, self.data, q)
        return pin.updateFramePlacement(self.model, self.data, fid).homogeneous

    def flange_pose(self, q: ArrayLike) -> FloatArray:
        return self.fk(q, P.FLANGE_FRAME)

    def hand_base_pose(self, q: ArrayLike) -> FloatArray:
        return self.fk(q, P.HAND_BASE_FRAME)

    def jacobian(self, q: ArrayLike, frame: str = P.HAND_BASE_FRAME) -> FloatArray:
        """(6, 7) frame Jacobian (linear; angular) in LOCAL_WORLD_ALIGNED axes."""
        q = np.asarray(q, dtype=np.float64).reshape(7)
        return pin.computeFrameJacobian(self.model, self.data, q, self.model.getFrameId(frame), _LWA)

    def random_q(self, rng: np.random.Generator) -> FloatArray:
        return rng.uniform(self.lower, self.upper)

    def ik(
        self,
        T_target: ArrayLike,
        q0: ArrayLike | None = None,
        frame: str = P.HAND_BASE_FRAME,
        *,
        pos_tol: float = 1e-4,
        rot_tol: float = 1e-3,
        max_iters: int = 150,
        restarts: int = 8,
        damping: float = 1e-6,
        max_step: float = 0.4,
        seed: int = 0,
    ) -> IKResult:
        """Joint values putting ``frame`` at ``T_target`` (4x4, arm base frame).

        Damped least squares on the SE(3) log error in the frame's local axes (with pinocchio's
        Jlog6 so large errors converge). The damping grows with the squared error
        (``damping + 0.1 * min(1, |e|^2)``, Levenberg-Marquardt style: robust far away, fast near
        the goal); steps are capped at ``max_step`` rad; joints pushed against a limit are frozen
        for that step and the values clipped to the limits after every step. Starts from ``q0``
        (warm start; default the home posture), then, if that does not converge, from up to
        ``restarts`` random postures (deterministic for a given ``seed``). Returns the best
        attempt; ``success`` when both tolerances are met.
        """
        target = pin.SE3(np.asarray(T_target, dtype=np.float64))
        fid = self.model.getFrameId(frame)
        model, data = self.model, self.data
        start = (
            self.home.copy()
            if q0 is None
            else np.clip(np.asarray(q0, dtype=np.float64), self.lower, self.upper)
        )
        rng = np.random.default_rng(seed)
        best: tuple[float, FloatArray, float, float] | None = None
        total = 0
        for attempt in range(restarts + 1):
            q = start if attempt == 0 else self.random_q(rng)
            for _ in range(max_iters):
                total += 1
                pin.forwardKinematics(model, data, q)
                current = pin.updateFramePlacement(model, data, fid)
                cMt = current.actInv(target)
                err = pin.log6(cMt).vector
                pos_err = norm(target.translation - current.translation)
                rot_err = norm(err[3:])
                score = pos_err + 0.1 * rot_err
                if best is None or score < best[0]:
                    best = (score, q.copy(), pos_err, rot_err)
                if pos_err < pos_tol and rot_err < rot_tol:
                    return IKResult(q.copy(), True, pos_err, rot_err, total)
                J = pin.computeFrameJacobian(model, data, q, fid, pin.ReferenceFrame.LOCAL)
                J = matmul(pin.Jlog6(cMt.inverse()), J)
                lam = damping + 0.1 * min(1.0, dot(err, err))
                # CPU-independent products and SPD solve (motiontrans.robots.portable), not BLAS
                dq = matmul(J.T, solve_spd(gram(J, lam), err))
                # Joints on a limit that the step would push further out are frozen and the step
                # re-solved with the others (a projected DLS step), so the rest still converge.
                blocked = ((q <= self.lower) & (dq < 0)) | ((q >= self.upper) & (dq > 0))
                if blocked.any():
                    Jf = J * ~blocked
                    dq = matmul(Jf.T, solve_spd(gram(Jf, lam), err))
                n = norm(dq)
                if n > max_step:
                    dq *= max_step / n
                q = np.clip(q + dq, self.lower, self.upper)
        assert best is not None
        _, q, pos_err, rot_err = best
        return IKResult(q, pos_err < pos_tol and rot_err < rot_tol, pos_err, rot_err, total)


class FrankaInspireKinematics:
    """Arm + hand: fingertips and hand frames in the arm base frame (composition of the two)."""

    def __init__(self) -> None:
        self.arm = FrankaKinematics()
        self.hand = InspireHandKinematics()

    def fingertip_positions(self, q_arm: ArrayLike, q_hand: ArrayLike) -> FloatArray:
        """(5, 3) fingertips in the ``panda_link0`` frame."""
        T = self.arm.hand_base_pose(q_arm)
        tips = self.hand.fingertip_positions(q_hand)
        return matmul(tips, T[:3, :3].T) + T[:3, 3]


def full_model() -> pin.Model:
    """The arm + hand as one pinocchio model (13 dofs after folding mimics), for users that want
    a single model (e.g. whole-body Jacobians). Joint order: ``model.names``; use
    ``model.joints[model.getJointId(name)].idx_q`` to place values."""
    return pin.buildModelFromXML(franka_inspire_urdf(), mimic=True)
