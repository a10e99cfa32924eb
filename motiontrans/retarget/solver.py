"""A batched Gauss-Newton solver for sequential (warm-started, regularised) hand retargeting.

Each frame t of an episode solves, as dex-retargeting does frame after frame,

    q_t = argmin_{lower <= q <= upper}  sum_v w_tv * huber_delta(|r_tv(q)|) + lambda * |q - q_{t-1}|^2,
    r_tv(q) = p_task(v)(q) - p_origin(v)(q) - y_tv

with q_{-1} the initial guess (mid-range, like dex-retargeting after a reset), huber = SmoothL1
(d^2 / 2 delta below delta, d - delta / 2 above) and the frame warm-started from q_{t-1}.

The solution of that *sequence* of problems is the fixed point of "every frame is stationary given
its predecessor", so it can be computed for all frames at once:

1. **Jacobi sweeps**: every frame takes one Gauss-Newton step (IRLS weights for the Huber terms,
   box constraints by an active set, backtracking so its own objective never grows) with the prior
   taken from its predecessor's *current* iterate. Information travels one frame per sweep, and the
   coupling contracts by about ``2 lambda / (H + 2 lambda)`` per frame, so a few sweeps bring every
   frame close.
2. **Trajectory Newton**: near the fixed point the stationarity conditions are linearised jointly:
   ``H_t d_t - 2 lambda d_{t-1} = -g_t``, a block-bidiagonal system whose forward substitution
   ``d_t = A_t d_{t-1} + b_t`` (``A_t = 2 lambda H_t^-1``) is an affine recurrence, solved for all
   frames by a parallel prefix scan (log2 N doubling steps) - no Python loop over frames.

It stops when no frame's own Gauss-Newton step exceeds ``tolerance`` (radians), i.e. when every frame
is a stationary point of its problem given the previous frame's solution: the same result as the
frame-by-frame loop (``schedule="sequential"``, kept as the reference), which the tests check.

Everything is vectorised over frames in a "structure of arrays" layout (frame index last), and the
Gauss-Newton systems use the Jacobian's sparsity: the joints split into independent blocks (for the
Inspire vector objective: each finger alone and the two thumb joints), solved in closed form for
blocks of one or two joints.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.retarget.chain import HandChain
from motiontrans.retarget.config import SolverConfig
from motiontrans.robots.portable import SparseRows, inv_spd_batched, is_positive_definite_batched, matmul


@dataclass(frozen=True)
class SolveStats:
    """How the solve went (deterministic for given inputs)."""

    schedule: str
    sweeps: int  # Jacobi sweeps (parallel) or total Gauss-Newton iterations (sequential)
    newton_steps: int
    converged: bool
    final_step: float  # largest remaining per-frame Gauss-Newton step (rad)


_TINY = 1e-200


def huber(d: FloatArray, delta: float) -> FloatArray:
    """SmoothL1 with beta = delta (torch.nn.SmoothL1Loss), on non-negative distances."""
    return np.where(d < delta, 0.5 * d * d / delta, d - 0.5 * delta)


def _components(n: int, edges: list[tuple[int, int]]) -> list[list[int]]:
    parent = list(range(n))

    def find(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    for a, b in edges:
        ra, rb = find(a), find(b)
        if ra != rb:
            parent[max(ra, rb)] = min(ra, rb)
    groups: dict[int, list[int]] = {}
    for i in range(n):
        groups.setdefault(find(i), []).append(i)
    return [groups[k] for k in sorted(groups)]


class SequenceSolver:
    """Solves the per-frame problems above for whole episodes (see the module docstring)."""

    def __init__(
        self,
        chain: HandChain,
        origin: ArrayLike,
        task: ArrayLike,
        huber_delta: float,
        regularization: float,
        config: SolverConfig | None = None,
    ) -> None:
        self.chain = chain
        self.config: SolverConfig = config or SolverConfig()
        self.delta = float(huber_delta)
        self.lam = float(regularization)
        origin, task = np.asarray(origin, dtype=np.intp), np.asarray(task, dtype=np.intp)
        F, nq, V = len(chain.frames), chain.nq, len(origin)
        self.nq, self.V = nq, V
        D = np.zeros((V, F))
        np.add.at(D, (np.arange(V), task), 1.0)
        np.add.at(D, (np.arange(V), origin), -1.0)
        self._D = D
        # CPU-independent products with the constant selection matrices (issue 26): dense `@` is
        # OpenBLAS's dgemm, whose kernel (summation order, FMA) OpenBLAS picks from the CPU
        self._D_rows, self._DT_rows = SparseRows(D), SparseRows(D.T)
        self.lower = chain.lower.copy()
        self.upper = chain.upper.copy()
        self._lo = self.lower[:, None]
        self._hi = self.upper[:, None]

        dep = (np.abs(D) @ chain.dependency.astype(np.float64)) > 0  # (V, nq) structural nonzeros
        pairs: list[tuple[int, int]] = [(i, i) for i in range(nq)]
        triples: list[tuple[int, int, int]] = []
        for v in range(V):
            cols = np.flatnonzero(dep[v])
            for a in range(len(cols)):
                for b in range(a, len(cols)):
                    i, j = int(cols[a]), int(cols[b])
                    triples.append((v, i, j))
                    if (i, j) not in pairs:
                        pairs.append((i, j))
        self._pair_index = {p: k for k, p in enumerate(pairs)}
        self._pair_i = np.array([p[0] for p in pairs], dtype=np.intp)
        self._pair_j = np.array([p[1] for p in pairs], dtype=np.intp)
        self._reg_pairs = np.where(self._pair_i == self._pair_j, 2.0 * self.lam, 0.0)[:, None]
        self._diag_pairs = np.array([self._pair_index[(i, i)] for i in range(nq)], dtype=np.intp)
        T = len(triples)
        self._tv = np.array([t[0] for t in triples], dtype=np.intp)
        self._ti = np.array([t[1] for t in triples], dtype=np.intp)
        self._tj = np.array([t[2] for t in triples], dtype=np.intp)
        M = np.zeros((len(pairs), T))
        for k, (_, i, j) in enumerate(triples):
            M[self._pair_index[(i, j)], k] = 1.0
        self._pair_map = M
        self._pair_rows = SparseRows(M)
        self._has_data = dep.any(axis=0)  # joints no vector depends on follow the prior only

        blocks = _components(nq, [(i, j) for i, j in pairs if i != j])
        self._b1 = np.array([b[0] for b in blocks if len(b) == 1], dtype=np.intp)
        b2 = [b for b in blocks if len(b) == 2]
        self._b2 = np.array(b2, dtype=np.intp).reshape(-1, 2)
        self._b2_pairs = np.array(
            [[self._pair_index[(a, a)], self._pair_index[(a, b)], self._pair_index[(b, b)]] for a, b in b2],
            dtype=np.intp,
        ).reshape(-1, 3)
        self._bn = [np.array(b, dtype=np.intp) for b in blocks if len(b) > 2]
        self.blocks = [tuple(b) for b in blocks]

    # ------------------------------------------------------------------------------------------
    # Objective pieces (all arrays frame-last: joints (nq, N), vectors (V, 3, N))

    def _vectors(self, pos: FloatArray) -> FloatArray:
        F, _, N = pos.shape
        return (self._D_rows @ pos.reshape(F, 3 * N)).reshape(self.V, 3, N)

    def data_loss(self, Qt: FloatArray, Yt: FloatArray, Wt: FloatArray) -> FloatArray:
        """(N,) weighted Huber loss of every frame at joint values Qt (nq, N)."""
        r = self._vectors(self.chain.positions_soa(Qt)) - Yt
        d = np.sqrt(np.einsum("vkn,vkn->vn", r, r))
        return (Wt * huber(d, self.delta)).sum(axis=0)

    def _linearise(
        self, Qt: FloatArray, Yt: FloatArray, Wt: FloatArray, exact: bool = False
    ) -> tuple[FloatArray, FloatArray, FloatArray]:
        """Data loss (N,), gradient (nq, N) and Hessian pairs (P, N).

        The Hessian is the IRLS Gauss-Newton one (``omega J^T J``, a majoriser of the Huber terms:
        safe far from the solution) or, with ``exact``, the true Hessian: the Huber curvature
        outside the quadratic zone (``-(c / d^3) (J^T r)(J^T r)^T``) and the kinematic curvature
        ``sum_f rf . d2 p_f``; frames where it is not positive definite fall back to IRLS.
        """
        kin = self.chain.evaluate(Qt, jacobian=True)
        J = kin.J
        assert J is not None
        F, nq, _, N = J.shape
        r = self._vectors(kin.pos) - Yt
        Jv = (self._D_rows @ J.reshape(F, nq * 3 * N)).reshape(self.V, nq, 3, N)
        d = np.sqrt(np.einsum("vkn,vkn->vn", r, r))
        loss = (Wt * huber(d, self.delta)).sum(axis=0)
        # IRLS weight rho'(d) / d: 1/delta inside the quadratic zone, 1/d outside.
        omega = Wt / np.maximum(d, self.delta)
        u = np.einsum("vikn,vkn->vin", Jv, r)  # J_v^T r_v
        g = np.einsum("vn,vin->in", omega, u)
        tv, ti, tj = self._tv, self._ti, self._tj
        h = omega[tv] * np.einsum("tkn,tkn->tn", Jv[tv, ti], Jv[tv, tj])
        Hp = self._pair_rows @ h
        if not exact:
            return loss, g, Hp
        outside = np.where(d > self.delta, Wt / np.maximum(d, self.delta) ** 3, 0.0)
        h_exact = h - outside[tv] * u[tv, ti] * u[tv, tj]
        rf = (self._DT_rows @ (omega[:, None] * r).reshape(self.V, 3 * N)).reshape(F, 3, N)
        S = self.chain.second_order(kin, rf)
        pi, pj = self._pair_i, self._pair_j
        He = self._pair_rows @ h_exact + S[pi, pj]
        ok = self._positive_definite(He + self._reg_pairs)
        return loss, g, np.where(ok, He, Hp)

    def _positive_definite(self, Hp: FloatArray) -> np.ndarray:
        """(N,) whether every block of the (regularised) Hessian is positive definite."""
        ok = np.ones(Hp.shape[1], dtype=bool)
        if len(self._b1):
            ok &= (Hp[self._diag_pairs[self._b1]] > 0).all(axis=0)
        if len(self._b2):
            ha, hab, hb = Hp[self._b2_pairs[:, 0]], Hp[self._b2_pairs[:, 1]], Hp[self._b2_pairs[:, 2]]
            ok &= ((ha > 0) & (ha * hb - hab * hab > 0)).all(axis=0)
        for idx in self._bn:
            ok &= is_positive_definite_batched(self._dense_block(Hp, idx))  # not LAPACK's eigvalsh
        return ok

    def _dense_block(self, Hp: FloatArray, idx: np.ndarray) -> FloatArray:
        n, N = len(idx), Hp.shape[1]
        H = np.zeros((N, n, n))
        for r_, i in enumerate(idx):
            for c_, j in enumerate(idx):
                key = (min(i, j), max(i, j))
                if key in self._pair_index:
                    H[:, r_, c_] = Hp[self._pair_index[key]]
        return H

    # ------------------------------------------------------------------------------------------
    # Block-wise Gauss-Newton step with an active set for the joint limits

    def _step(
        self, Qt: FloatArray, g: FloatArray, Hp: FloatArray, want_inverse: bool
    ) -> tuple[FloatArray, list | None]:
        """Per-frame step (nq, N) = -H_FF^-1 g_F (0 on joints held at a limit), and optionally the
        blocks' (2 lambda H_FF^-1) for the trajectory recurrence."""
        blocked = ((Qt <= self._lo) & (g > 0)) | ((Qt >= self._hi) & (g < 0))
        free = ~blocked
        step = np.zeros_like(Qt)
        inv: list | None = [] if want_inverse else None
        two_lam = 2.0 * self.lam
        if len(self._b1):
            i = self._b1
            h = Hp[self._diag_pairs[i]]
            hinv = np.where(free[i], 1.0 / h, 0.0)
            step[i] = -hinv * g[i]
            if inv is not None:
                inv.append(two_lam * hinv)
        if len(self._b2):
            a, b = self._b2[:, 0], self._b2[:, 1]
            ha, hab, hb = Hp[self._b2_pairs[:, 0]], Hp[self._b2_pairs[:, 1]], Hp[self._b2_pairs[:, 2]]
            fa, fb = free[a], free[b]
            both = fa & fb
            det = np.where(both, ha * hb - hab * hab, 1.0)
            i11 = np.where(both, hb / det, np.where(fa, 1.0 / ha, 0.0))
            i22 = np.where(both, ha / det, np.where(fb, 1.0 / hb, 0.0))
            i12 = np.where(both, -hab / det, 0.0)
            step[a] = -(i11 * g[a] + i12 * g[b])
            step[b] = -(i12 * g[a] + i22 * g[b])
            if inv is not None:
                inv.append(two_lam * np.stack([i11, i12, i22]))
        for idx in self._bn:
            n = len(idx)
            H = self._dense_block(Hp, idx)
            f = free[idx].T  # (N, n)
            mask = f[:, :, None] & f[:, None, :]
            H = np.where(mask, H, 0.0) + np.where(~f, 1.0, 0.0)[:, :, None] * np.eye(n)
            Hinv = inv_spd_batched(H) * mask  # not LAPACK's getrf/getri
            step[idx] = -np.einsum("nij,jn->in", Hinv, g[idx])
            if inv is not None:
                inv.append(two_lam * Hinv)
        return step, inv

    def _regularise(self, Qt: FloatArray, prior: FloatArray, g: FloatArray, Hp: FloatArray) -> None:
        g += 2.0 * self.lam * (Qt - prior)
        Hp[self._diag_pairs] += 2.0 * self.lam
        # A joint no vector depends on and lambda = 0: keep the system regular (it stays put).
        if not self._has_data.all() and self.lam == 0.0:
            Hp[self._diag_pairs[~self._has_data]] += 1.0

    def _objective(self, loss: FloatArray, Qt: FloatArray, prior: FloatArray) -> FloatArray:
        dq = Qt - prior
        return loss + self.lam * np.einsum("in,in->n", dq, dq)

    def _line_search(
        self,
        Qt: FloatArray,
        step: FloatArray,
        prior: FloatArray,
        f0: FloatArray,
        Yt: FloatArray,
        Wt: FloatArray,
    ) -> FloatArray:
        """Q + alpha step (clipped) with alpha halved per frame until the frame's objective does not
        grow; frames that never improve keep their values."""
        Qn = np.clip(Qt + step, self._lo, self._hi)
        bad = self._objective(self.data_loss(Qn, Yt, Wt), Qn, prior) > f0 + 1e-15 * (1.0 + np.abs(f0))
        alpha = 1.0
        for _ in range(self.config.line_search):
            if not bad.any():
                return Qn
            alpha *= 0.5
            cols = np.flatnonzero(bad)
            Qb = np.clip(Qt[:, cols] + alpha * step[:, cols], self._lo, self._hi)
            fb = self._objective(self.data_loss(Qb, Yt[..., cols], Wt[:, cols]), Qb, prior[:, cols])
            Qn[:, cols] = Qb
            ok = fb <= f0[cols] + 1e-15 * (1.0 + np.abs(f0[cols]))
            bad[cols[ok]] = False
        if bad.any():
            Qn[:, bad] = Qt[:, bad]
        return Qn

    # ------------------------------------------------------------------------------------------

    def initial_guess(self) -> FloatArray:
        if self.config.initial == "open":
            return np.clip(np.zeros(self.nq), self.lower, self.upper)
        return 0.5 * (self.lower + self.upper)

    def solve(
        self, y: ArrayLike, weights: ArrayLike, q_init: ArrayLike | None = None
    ) -> tuple[FloatArray, SolveStats]:
        """Joint values (N, nq) for targets ``y`` (N, V, 3) and weights (N, V) of one episode."""
        y = np.asarray(y, dtype=np.float64)
        weights = np.asarray(weights, dtype=np.float64)
        if y.ndim != 3 or y.shape[1:] != (self.V, 3) or weights.shape != y.shape[:2]:
            raise ValueError(
                f"expected targets (N, {self.V}, 3) and weights (N, {self.V}), got {y.shape}, {weights.shape}"
            )
        q0 = (
            self.initial_guess()
            if q_init is None
            else np.clip(np.asarray(q_init, dtype=np.float64), self.lower, self.upper)
        )
        N = y.shape[0]
        if N == 0:
            return np.zeros((0, self.nq)), SolveStats(self.config.schedule, 0, 0, True, 0.0)
        Yt = np.ascontiguousarray(y.transpose(1, 2, 0))
        Wt = np.ascontiguousarray(weights.T)
        if self.config.schedule == "sequential":
            return self._solve_sequential(Yt, Wt, q0)
        return self._solve_parallel(Yt, Wt, q0)

    def _solve_parallel(
        self, Yt: FloatArray, Wt: FloatArray, q0: FloatArray
    ) -> tuple[FloatArray, SolveStats]:
        cfg = self.config
        N = Yt.shape[2]
        Qt = np.repeat(q0[:, None], N, axis=1)
        prior = np.empty_like(Qt)
        prior[:, 0] = q0

        def linearise(exact: bool) -> tuple[FloatArray, FloatArray, FloatArray]:
            prior[:, 1:] = Qt[:, :-1]
            loss, g, Hp = self._linearise(Qt, Yt, Wt, exact)
            self._regularise(Qt, prior, g, Hp)
            return loss, g, Hp

        sweeps = 0
        newton = 0
        last = np.inf
        converged = False
        step_max = np.inf
        while sweeps + newton < cfg.max_sweeps + cfg.max_newton:
            use_newton = last < cfg.newton_switch and newton < cfg.max_newton
            loss, g, Hp = linearise(use_newton)
            step, inv = self._step(Qt, g, Hp, want_inverse=use_newton)
            step_max = float(np.abs(step).max())
            if step_max <= cfg.tolerance:
                converged = True
                break
            if use_newton and step_max < 2.0 * last:
                assert inv is not None
                newton += 1
                Qt = np.clip(Qt + self._recurrence(step, inv), self._lo, self._hi)
            else:
                if sweeps >= cfg.max_sweeps:
                    break
                sweeps += 1
                Qt = self._line_search(Qt, step, prior, self._objective(loss, Qt, prior), Yt, Wt)
            last = step_max
        return Qt.T.copy(), SolveStats("parallel", sweeps, newton, converged, step_max)

    def _recurrence(self, b: FloatArray, inv: list) -> FloatArray:
        """Solve d_t = A_t d_{t-1} + b_t (d_{-1} = 0) for all t by a doubling (Hillis-Steele) scan,
        block by block; A_t = 2 lambda H_t^-1 of each block (frame 0 has a fixed prior: A_0 = 0)."""
        d = b.copy()
        N = d.shape[1]
        k = 0
        if len(self._b1):
            i = self._b1
            A = inv[k].copy()
            k += 1
            A[:, 0] = 0.0
            x = d[i]
            s = 1
            while s < N and np.abs(A[:, s:]).max() > 1e-18:
                x_new = x.copy()
                x_new[:, s:] += A[:, s:] * x[:, :-s]
                A_new = A.copy()
                A_new[:, s:] = A[:, s:] * A[:, :-s]
                A_new[:, :s] = 0.0
                A_new[np.abs(A_new) < _TINY] = 0.0  # no denormals (slow) in the shrinking products
                x, A = x_new, A_new
                s *= 2
            d[i] = x
        if len(self._b2):
            a_idx, b_idx = self._b2[:, 0], self._b2[:, 1]
            a11, a12, a22 = (m.copy() for m in inv[k])
            k += 1
            a21 = a12.copy()
            for m in (a11, a12, a21, a22):
                m[:, 0] = 0.0
            x1, x2 = d[a_idx], d[b_idx]
            s = 1
            while s < N and max(np.abs(m[:, s:]).max() for m in (a11, a12, a21, a22)) > 1e-18:
                y1, y2 = x1.copy(), x2.copy()
                y1[:, s:] += a11[:, s:] * x1[:, :-s] + a12[:, s:] * x2[:, :-s]
                y2[:, s:] += a21[:, s:] * x1[:, :-s] + a22[:, s:] * x2[:, :-s]
                n11, n12, n21, n22 = (m.copy() for m in (a11, a12, a21, a22))
                n11[:, s:] = a11[:, s:] * a11[:, :-s] + a12[:, s:] * a21[:, :-s]
                n12[:, s:] = a11[:, s:] * a12[:, :-s] + a12[:, s:] * a22[:, :-s]
                n21[:, s:] = a21[:, s:] * a11[:, :-s] + a22[:, s:] * a21[:, :-s]
                n22[:, s:] = a21[:, s:] * a12[:, :-s] + a22[:, s:] * a22[:, :-s]
                for m in (n11, n12, n21, n22):
                    m[:, :s] = 0.0
                    m[np.abs(m) < _TINY] = 0.0
                x1, x2 = y1, y2
                a11, a12, a21, a22 = n11, n12, n21, n22
                s *= 2
            d[a_idx], d[b_idx] = x1, x2
        for idx in self._bn:
            A = inv[k].copy()  # (N, n, n)
            k += 1
            A[0] = 0.0
            x = d[idx].T.copy()  # (N, n)
            s = 1
            while s < N and np.abs(A[s:]).max() > 1e-18:
                x_new = x.copy()
                x_new[s:] += np.einsum("nij,nj->ni", A[s:], x[:-s])
                A_new = A.copy()
                A_new[s:] = matmul(A[s:], A[:-s])
                A_new[:s] = 0.0
                x, A = x_new, A_new
                s *= 2
            d[idx] = x.T
        return d

    def _solve_sequential(
        self, Yt: FloatArray, Wt: FloatArray, q0: FloatArray
    ) -> tuple[FloatArray, SolveStats]:
        cfg = self.config
        N = Yt.shape[2]
        out = np.empty((N, self.nq))
        prev = q0[:, None].copy()
        total = 0
        converged = True
        worst = 0.0
        for t in range(N):
            y, w = Yt[..., t : t + 1], Wt[:, t : t + 1]
            q = prev.copy()
            ok = False
            step_max = np.inf
            for _ in range(cfg.max_iterations):
                # IRLS far from the solution, the exact Hessian (with IRLS fallback) close to it.
                loss, g, Hp = self._linearise(q, y, w, exact=step_max < cfg.newton_switch)
                self._regularise(q, prev, g, Hp)
                step, _ = self._step(q, g, Hp, want_inverse=False)
                step_max = float(np.abs(step).max())
                if step_max <= cfg.tolerance:
                    ok = True
                    break
                total += 1
                q = self._line_search(q, step, prev, self._objective(loss, q, prev), y, w)
            converged &= ok
            worst = max(worst, step_max)
            out[t] = q[:, 0]
            prev = q
        return out, SolveStats("sequential", total, 0, converged, worst)


def low_pass(x: ArrayLike, alpha: float) -> FloatArray:
    """Exponential filter y_0 = x_0, y_t = y_{t-1} + alpha (x_t - y_{t-1}) along axis 0 (one
    episode: the state starts fresh with every call)."""
    x = np.asarray(x, dtype=np.float64)
    if alpha >= 1.0 or len(x) == 0:
        return x.copy()
    from scipy.signal import lfilter

    zi = (1.0 - alpha) * x[:1]
    y, _ = lfilter([alpha], [1.0, alpha - 1.0], x, axis=0, zi=zi)
    return y
