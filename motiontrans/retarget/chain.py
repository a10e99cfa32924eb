"""Batched forward kinematics and point Jacobians of a revolute hand, read out of a pinocchio model.

pinocchio evaluates one configuration per call (about a microsecond, but every Python call and array
conversion costs as much again), while the retargeting solver wants the fingertips of *every frame of
a session* at once. :class:`HandChain` reads the kinematic tree out of the pinocchio model once (joint
placements, axes, mimic scaling/offset, frame placements) and evaluates it with numpy for ``N``
configurations together. The tests check it against pinocchio itself (to 1e-12), so pinocchio stays
the model's single source of truth.

Layout ("structure of arrays"): the frame index ``n`` is the **last** axis everywhere, so that every
operation works on long contiguous rows. A joint's world rotation is stored as ``S[b, a, n] =
R_n[a, b]`` (column ``b`` of R as a (3, N) block); then ``R @ C`` for a constant 3x3 ``C`` is the
single matrix product ``C.T @ S.reshape(3, 3N)``, which is what numpy does fast (small batched
3x3 products are slow in numpy). Per joint one such product gives the rotated placement, the
joint's world axis and its origin at once.

Supported joints: revolute (any axis, including pinocchio's folded mimic joints); frames hang on
joints with a fixed placement. Joint values are given in a caller-chosen order of the *actuated*
joints (the retargeting code uses the canonical ``HAND_JOINT_ORDER``); a mimic joint's angle is
``scaling * q[primary] + offset``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import SparseRows, matmul


def _skew(a: FloatArray) -> FloatArray:
    return np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])


@dataclass(frozen=True)
class _Joint:
    index: int  # pinocchio joint id
    parent: int  # pinocchio joint id of the parent (0: root)
    q_index: int  # actuated joint whose value drives it
    scaling: float
    offset: float
    has_children: bool
    frames: tuple[int, ...]  # indices of the requested frames attached to this joint
    # Rows multiplied by the parent's rotation: [A.T, B.T, C.T] (9, only with children), t, u, then
    # per attached frame (A f, B f, C f), with A = R0, B = R0 K, C = R0 K K, u = R0 a, f the frame's
    # offset: the joint's rotation is R_par (A + sin B + (1 - cos) C).
    G: FloatArray


@dataclass(frozen=True)
class Kinematics:
    """One batched evaluation (frame index last)."""

    pos: FloatArray  # (F, 3, N) frame positions
    origins: FloatArray  # (nj, 3, N) joint origins
    axes: FloatArray  # (nj, 3, N) joint axes (world)
    cols: FloatArray | None = None  # (E, 3, N) w_j x (p_f - o_j) per Jacobian entry
    J: FloatArray | None = None  # (F, nq, 3, N) position Jacobians


class HandChain:
    """Positions, Jacobians and second derivatives of named frames for many configurations at once.

    ``frames`` are pinocchio frame names (links, fingertips, or the root frame itself). Positions are
    in the model's root frame (for the hand model: the hand base).
    """

    def __init__(self, model: pin.Model, joint_names: tuple[str, ...], frames: tuple[str, ...]) -> None:
        self.joint_names = tuple(joint_names)
        self.frames = tuple(frames)
        nq = len(joint_names)
        self.nq = nq
        ids = [int(model.getJointId(n)) for n in joint_names]
        missing = [n for n, i in zip(joint_names, ids, strict=True) if i >= model.njoints]
        if missing:
            raise KeyError(f"joints not in the model: {missing}")
        pin_to_ours = {int(model.joints[i].idx_q): k for k, i in enumerate(ids)}
        if model.nq != nq or sorted(pin_to_ours) != list(range(model.nq)):
            raise ValueError(f"joint_names must name every actuated joint of the model (nq={model.nq})")
        self.lower = np.array([model.lowerPositionLimit[model.joints[i].idx_q] for i in ids])
        self.upper = np.array([model.upperPositionLimit[model.joints[i].idx_q] for i in ids])

        fids = [int(model.getFrameId(n)) for n in frames]
        bad = [n for n, f in zip(frames, fids, strict=True) if f >= len(model.frames)]
        if bad:
            raise KeyError(f"frames not in the model: {bad}")
        frame_joint = [int(model.frames[f].parentJoint) for f in fids]
        frame_offset = [np.asarray(model.frames[f].placement.translation) for f in fids]
        self._root_frames = [k for k, j in enumerate(frame_joint) if j == 0]
        self._root_offsets = [frame_offset[k] for k in self._root_frames]

        data = model.createData()
        pin.forwardKinematics(model, data, pin.neutral(model))
        parents = [int(model.parents[i]) for i in range(model.njoints)]
        self._joints: list[_Joint] = []
        for i in range(1, model.njoints):
            joint = model.joints[i]
            S = np.asarray(data.joints[i].S).reshape(6)
            scaling, offset = 1.0, 0.0
            if joint.shortname() == "JointModelMimic":
                mimic = joint.extract()
                scaling, offset = float(mimic.scaling), float(mimic.offset)
            if np.linalg.norm(S[:3]) > 1e-12 or abs(np.linalg.norm(S[3:]) - abs(scaling)) > 1e-9:
                raise ValueError(f"joint {model.names[i]!r} ({joint.shortname()}) is not revolute")
            axis = S[3:] / scaling
            R0 = np.asarray(model.jointPlacements[i].rotation)
            t0 = np.asarray(model.jointPlacements[i].translation)
            K = _skew(axis)
            A, B, C = R0, matmul(R0, K), matmul(matmul(R0, K), K)  # portable: constants too
            has_children = i in parents[1:]
            attached = tuple(k for k, j in enumerate(frame_joint) if j == i)
            rows = [A.T, B.T, C.T] if has_children else []
            rows += [t0[None], matmul(R0, axis)[None]]
            for k in attached:
                f = frame_offset[k]
                rows += [matmul(A, f)[None], matmul(B, f)[None], matmul(C, f)[None]]
            self._joints.append(
                _Joint(
                    i,
                    parents[i],
                    pin_to_ours[int(joint.idx_q)],
                    scaling,
                    offset,
                    has_children,
                    attached,
                    np.vstack(rows),
                )
            )
        self._slot = {j.index: s for s, j in enumerate(self._joints)}
        by_id = {j.index: j for j in self._joints}

        # First-order entries (frame k, joint j) for every joint j on the path root -> frame k: the
        # column of actuated joint q_index[j] gains scaling[j] * (w_j x (p_k - o_j)).
        paths: list[list[int]] = []
        entries: list[tuple[int, int]] = []
        for k, j in enumerate(frame_joint):
            path = []
            while j > 0:
                entries.append((k, j))
                path.append(j)
                j = by_id[j].parent
            paths.append(path[::-1])  # root first
        F, E = len(frames), len(entries)
        scatter = np.zeros((F * nq, E))
        for e, (k, j) in enumerate(entries):
            scatter[k * nq + by_id[j].q_index, e] += by_id[j].scaling
        self._scatter = scatter
        self._scatter_rows = SparseRows(scatter)  # fixed-order sums: dense `@` is CPU-dependent dgemm
        self._entry_frame = np.array([k for k, _ in entries], dtype=np.intp)
        self._entry_slot = np.array([self._slot[j] for _, j in entries], dtype=np.intp)
        self._n_entries = E
        entry_of = {pair: e for e, pair in enumerate(entries)}
        # Which actuated joints move which frame: the Jacobian's sparsity pattern (F, nq).
        self.dependency = np.abs(scatter).reshape(F, nq, E).sum(axis=2) > 0

        # Second-order entries: for joints a (ancestor or equal) and b on a frame's path,
        # d2 p / d theta_a d theta_b = w_a x (w_b x (p - o_b)) = w_a x cols[(frame, b)].
        e2_frame, e2_axis, e2_col = [], [], []
        scatter2 = []
        for k, path in enumerate(paths):
            for ia, a in enumerate(path):
                for b in path[ia:]:
                    e2_frame.append(k)
                    e2_axis.append(self._slot[a])
                    e2_col.append(entry_of[(k, b)])
                    qa, qb = by_id[a].q_index, by_id[b].q_index
                    coef = by_id[a].scaling * by_id[b].scaling
                    row = np.zeros(nq * nq)
                    if qa == qb:
                        row[qa * nq + qa] = coef * (2.0 if a != b else 1.0)
                    else:
                        row[qa * nq + qb] = coef
                        row[qb * nq + qa] = coef
                    scatter2.append(row)
        self._e2_frame = np.array(e2_frame, dtype=np.intp)
        self._e2_axis = np.array(e2_axis, dtype=np.intp)
        self._e2_col = np.array(e2_col, dtype=np.intp)
        self._scatter2 = np.array(scatter2).T.reshape(nq * nq, -1)
        self._scatter2_rows = SparseRows(self._scatter2)

    # ------------------------------------------------------------------------------------------

    def evaluate(self, Qt: FloatArray, jacobian: bool = True) -> Kinematics:
        """Kinematics for joint values Qt (nq, N) (frame index last)."""
        N = Qt.shape[1]
        nj = len(self._joints)
        F = len(self.frames)
        rot: dict[int, FloatArray] = {}
        origins = np.empty((nj, 3, N))
        axes = np.empty((nj, 3, N))
        pos = np.empty((F, 3, N))
        for k, f in zip(self._root_frames, self._root_offsets, strict=True):
            pos[k] = f[:, None]
        for slot, j in enumerate(self._joints):
            theta = Qt[j.q_index] * j.scaling + j.offset if (j.scaling != 1.0 or j.offset) else Qt[j.q_index]
            s = np.sin(theta)
            c1 = 1.0 - np.cos(theta)
            if j.parent == 0:
                X = j.G[:, :, None]  # the root's rotation is the identity: rows are constants
                par_origin = 0.0
            else:
                # G (rows, 3) times the parent's rotation (3, 3N): three element-wise products
                # added in order, not `@` (OpenBLAS's dgemm kernel, and so the bits, follow the CPU)
                Rp = rot[j.parent]
                X = (j.G[:, 0:1] * Rp[0] + j.G[:, 1:2] * Rp[1] + j.G[:, 2:3] * Rp[2]).reshape(len(j.G), 3, N)
                par_origin = origins[self._slot[j.parent]]
            r = 0
            if j.has_children:
                rot[j.index] = (X[0:3] + s * X[3:6] + c1 * X[6:9]).reshape(3, 3 * N)
                r = 9
            o = par_origin + X[r]
            origins[slot] = o
            axes[slot] = X[r + 1]
            for m, k in enumerate(j.frames):
                base = r + 2 + 3 * m
                pos[k] = o + X[base] + s * X[base + 1] + c1 * X[base + 2]
        if not jacobian:
            return Kinematics(pos, origins, axes)
        w = axes[self._entry_slot]  # (E, 3, N)
        d = pos[self._entry_frame] - origins[self._entry_slot]
        cols = _cross(w, d)
        J = (self._scatter_rows @ cols.reshape(self._n_entries, 3 * N)).reshape(F, self.nq, 3, N)
        return Kinematics(pos, origins, axes, cols, J)

    def second_order(self, kin: Kinematics, weights: FloatArray) -> FloatArray:
        """(nq, nq, N) sum_f weights_f . d2 p_f / dq dq for per-frame weight vectors (F, 3, N)."""
        assert kin.cols is not None
        N = kin.pos.shape[2]
        X = _cross(kin.axes[self._e2_axis], kin.cols[self._e2_col])  # (E2, 3, N)
        S = np.einsum("ekn,ekn->en", X, weights[self._e2_frame])
        return (self._scatter2_rows @ S).reshape(self.nq, self.nq, N)

    def positions_soa(self, Qt: FloatArray) -> FloatArray:
        """(F, 3, N) frame positions for joint values Qt (nq, N)."""
        return self.evaluate(Qt, jacobian=False).pos

    def positions_and_jacobians_soa(self, Qt: FloatArray) -> tuple[FloatArray, FloatArray]:
        """(F, 3, N) positions and (F, nq, 3, N) position Jacobians for joint values Qt (nq, N)."""
        kin = self.evaluate(Qt, jacobian=True)
        assert kin.J is not None
        return kin.pos, kin.J

    # Conventional (N, ...) layouts, for callers and tests.

    def _soa(self, Q: ArrayLike) -> FloatArray:
        return np.ascontiguousarray(np.asarray(Q, dtype=np.float64).reshape(-1, self.nq).T)

    def positions(self, Q: ArrayLike) -> FloatArray:
        """(N, F, 3) frame positions for configurations Q (N, nq)."""
        return self.positions_soa(self._soa(Q)).transpose(2, 0, 1)

    def positions_and_jacobians(self, Q: ArrayLike) -> tuple[FloatArray, FloatArray]:
        """(N, F, 3) positions and (N, F, 3, nq) position Jacobians w.r.t. Q (N, nq)."""
        pos, J = self.positions_and_jacobians_soa(self._soa(Q))
        return pos.transpose(2, 0, 1), J.transpose(3, 0, 2, 1)

    def hessians(self, Q: ArrayLike) -> FloatArray:
        """(N, F, 3, nq, nq) second derivatives of the frame positions (for tests; slow-ish)."""
        Qt = self._soa(Q)
        kin = self.evaluate(Qt, jacobian=True)
        F, N = len(self.frames), Qt.shape[1]
        out = np.empty((N, F, 3, self.nq, self.nq))
        for k in range(F):
            for a in range(3):
                w = np.zeros((F, 3, N))
                w[k, a] = 1.0
                out[:, k, a] = self.second_order(kin, w).transpose(2, 0, 1)
        return out


def _cross(w: FloatArray, d: FloatArray) -> FloatArray:
    """Cross products along axis 1 of (E, 3, N) arrays."""
    out = np.empty(np.broadcast_shapes(w.shape, d.shape))
    out[:, 0] = w[:, 1] * d[:, 2] - w[:, 2] * d[:, 1]
    out[:, 1] = w[:, 2] * d[:, 0] - w[:, 0] * d[:, 2]
    out[:, 2] = w[:, 0] * d[:, 1] - w[:, 1] * d[:, 0]
    return out
