"""CPU-independent float64 helpers: exact bits on fixed inputs, and the robot path's modules use
them instead of BLAS/LAPACK (``@``, ``np.dot``, 1-D ``np.linalg.norm``, ``np.linalg.solve``...)."""

from __future__ import annotations

import ast
import math
from pathlib import Path

import numpy as np
import pytest

from motiontrans.robots.portable import compose, dot, gram, matmul, norm, solve_spd

ROOT = Path(__file__).resolve().parents[2]
# Modules whose numbers reach a robot recording (IK, control loop, grasp assist, trajectory, camera
# and head poses, the generated robot model): no BLAS/LAPACK call may be written in them.
BLAS_FREE_MODULES = (
    "motiontrans/robots/portable.py",
    "motiontrans/robots/kinematics.py",
    "motiontrans/robots/params.py",
    "motiontrans/robots/tree.py",
    "motiontrans/robots/urdf.py",
    "motiontrans/robots/mjcf.py",
    "motiontrans/sim/robot_demo.py",
    "motiontrans/sim/grasp.py",
    "motiontrans/sim/motion.py",
    "motiontrans/sim/camera.py",
    "motiontrans/sim/headset.py",
)
# np.einsum stays allowed: without ``optimize`` it runs numpy's own loops (built for the baseline
# CPU, not dispatched), which gave the same bits under every emulated CPU.
_BLAS_CALLS = {"dot", "vdot", "inner", "matmul", "tensordot"}
_LAPACK_CALLS = {"inv", "solve", "pinv", "svd", "lstsq", "det", "eig", "eigh", "cholesky", "qr"}


def _inputs() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    r = np.random.default_rng(7)  # uniform draws: integer arithmetic only, the same on every CPU
    return r.uniform(-1, 1, (6, 7)), r.uniform(-0.1, 0.1, 6), r.uniform(-1, 1, 7)


def test_fixed_inputs_give_fixed_bits() -> None:
    J, e, v = _inputs()
    assert J[0, 0].hex() == "0x1.00320d4f8f2a4p-2" and e[0].hex() == "0x1.00a9034645260p-9"
    assert dot(J[0], v).hex() == "0x1.bc343e35d948ap-1"
    assert norm(v).hex() == "0x1.45da22a97855fp+0"
    assert [x.hex() for x in matmul(J, v)] == [
        "0x1.bc343e35d948ap-1",
        "0x1.dcdc9ac4930ddp-1",
        "-0x1.41a0107aed7c6p-2",
        "-0x1.43aeff892f484p-4",
        "0x1.94c881f064546p-1",
        "0x1.4aee425f876e6p-1",
    ]
    assert matmul(J, J.T)[2, 4].hex() == "-0x1.5af3c75f2d208p+0"
    assert [x.hex() for x in solve_spd(gram(J, 1e-4), e)] == [
        "-0x1.d086d67648c35p-3",
        "0x1.18a8d4296de81p-1",
        "0x1.a122d5cd7bc1dp-2",
        "0x1.c6c41444ed5b9p-3",
        "-0x1.7ff1c07e5f5adp-3",
        "0x1.350329e5b575ep-4",
    ]


def test_products_add_in_order() -> None:
    J, _, v = _inputs()
    rows = J.tolist()
    expected = []
    for row in rows:
        s = 0.0
        for a, b in zip(row, v.tolist(), strict=True):
            s += a * b
        expected.append(s)
    assert matmul(J, v).tolist() == expected
    G = gram(J, 0.5)
    assert np.array_equal(G, G.T)  # symmetric bit for bit
    assert G[1, 1] == dot(J[1], J[1]) + 0.5 and G[1, 2] == dot(J[1], J[2])
    assert norm(v) == math.sqrt(dot(v, v))


def test_results_agree_with_numpy() -> None:
    J, e, v = _inputs()
    poses = np.random.default_rng(3).uniform(-1, 1, (5, 4, 4))
    np.testing.assert_allclose(matmul(J, J.T), J @ J.T, rtol=0, atol=1e-14)
    np.testing.assert_allclose(matmul(poses, poses[0]), poses @ poses[0], rtol=0, atol=1e-14)
    np.testing.assert_allclose(
        compose(poses[0], poses[1], poses[2]), poses[0] @ poses[1] @ poses[2], atol=1e-14
    )
    A = J @ J.T + 1e-4 * np.eye(6)
    np.testing.assert_allclose(solve_spd(gram(J, 1e-4), e), np.linalg.solve(A, e), rtol=1e-12, atol=1e-14)
    assert abs(norm(v) - float(np.linalg.norm(v))) < 1e-15


def test_ik_step_equals_the_pseudo_inverse_form() -> None:
    """The IK step z + J^T (J J^T + d I)^-1 (e - J z) is J^+ e + (I - J^+ J) z, J^+ the damped
    pseudo-inverse J^T (J J^T + d I)^-1 (the form the IK was written in first)."""
    J, e, v = _inputs()
    z = 0.05 * v
    pinv = J.T @ np.linalg.inv(J @ J.T + 1e-4 * np.eye(6))
    reference = pinv @ e + (np.eye(7) - pinv @ J) @ z
    step = z + matmul(J.T, solve_spd(gram(J, 1e-4), e - matmul(J, z)))
    np.testing.assert_allclose(step, reference, rtol=0, atol=1e-12)


def test_bad_inputs_are_refused() -> None:
    with pytest.raises(ValueError, match="do not chain"):
        matmul(np.zeros((2, 3)), np.zeros(2))
    with pytest.raises(np.linalg.LinAlgError, match="not positive definite"):
        solve_spd(np.array([[1.0, 2.0], [2.0, 1.0]]), np.ones(2))
    with pytest.raises(ValueError):
        dot(np.ones(2), np.ones(3))


def _blas_uses(source: str, label: str) -> list[str]:
    """``@`` operators, BLAS-backed numpy calls and LAPACK calls in a module's source, by line (1-D
    ``norm``: without an ``axis``, numpy sends it to BLAS ``ddot``; with one it is an element-wise
    reduction)."""
    found: list[tuple[int, str]] = []
    for node in ast.walk(ast.parse(source)):
        line = getattr(node, "lineno", 0)
        if isinstance(node, ast.BinOp | ast.AugAssign) and isinstance(node.op, ast.MatMult):
            found.append((line, "@"))
        if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute):
            name, owner = node.func.attr, ast.unparse(node.func.value)
            linalg = owner.endswith("linalg")
            if (owner == "np" and name in _BLAS_CALLS) or (linalg and name in _LAPACK_CALLS):
                found.append((line, f"{owner}.{name}"))
            if linalg and name == "norm" and all(k.arg != "axis" for k in node.keywords):
                found.append((line, f"{owner}.norm without axis"))
            if name == "dot" and owner != "np":
                found.append((line, ".dot"))
    return [f"{label}:{line} {what}" for line, what in sorted(found)]


def test_robot_path_modules_call_no_blas() -> None:
    uses = [use for module in BLAS_FREE_MODULES for use in _blas_uses((ROOT / module).read_text(), module)]
    assert uses == [], "use motiontrans.robots.portable instead: " + "; ".join(uses)


def test_the_check_sees_each_kind_of_call() -> None:
    source = "a @ b\na @= b\nnp.dot(a, b)\nnp.linalg.solve(a, b)\n"
    source += "np.linalg.norm(a)\nnp.linalg.norm(a, axis=1)\nx.dot(y)\n"
    assert _blas_uses(source, "probe") == [
        "probe:1 @",
        "probe:2 @",
        "probe:3 np.dot",
        "probe:4 np.linalg.solve",
        "probe:5 np.linalg.norm without axis",
        "probe:7 .dot",
    ]
