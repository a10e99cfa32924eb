"""A robot episode's numbers do not depend on the CPU (issue 15: a fresh clone on another machine
reproduces the committed robot recordings).

OpenBLAS picks its kernels from the CPU at run time, so the robot path (IK, control loop, grasp
assist, trajectory, distractor placement) must not call BLAS or LAPACK: one episode runs here with
those numpy entry points made to fail. NumPy's own SIMD loops are picked from the CPU too: the same
episode, run in a child process with NumPy's dispatched CPU features switched off
(``NPY_DISABLE_CPU_FEATURES``, down to the baseline), gives the same bits.
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng, run_robot_episode
from motiontrans.sim.recorders import robot_camera_pose
from motiontrans.sim.robot_demo import RobotRig
from motiontrans.sim.scenes import SCENES
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.world import World

ROOT = Path(__file__).resolve().parents[2]
TASK = "bread_pad"  # a grasp (the assist's weld), a carry and a release


def episode_digest() -> str:
    """sha256 of one robot episode's recorded numbers (joints, velocities, measured and commanded
    poses, hand joints) and of a robot session's camera pose."""
    task = TASKS.get(TASK)
    world = World(SCENES.get("green_table"), task.props, "robot", CameraIntrinsics.zed2_like(32, 18))
    rig = RobotRig(world)
    rng = episode_rng(0, TASK, 0)
    digest = hashlib.sha256(robot_camera_pose(rng).tobytes())
    outcome = run_robot_episode(world, rig, task, rng, distractor_share=1.0)
    for t in outcome.robot_ticks:
        for a in (t.q, t.dq, t.T_base_flange, t.hand_q, t.T_base_flange_cmd, t.hand_cmd):
            digest.update(np.ascontiguousarray(a, dtype=np.float64).tobytes())
    digest.update(f"{outcome.report.score!r} {outcome.max_ik_error!r}".encode())
    return digest.hexdigest()


@pytest.fixture(scope="module")
def here() -> str:
    return episode_digest()


def _refuse(name: str):
    def call(*args, **kwargs):
        raise AssertionError(f"the robot path called {name} (BLAS/LAPACK: CPU-dependent bits)")

    return call


def test_a_robot_episode_calls_no_blas_or_lapack(monkeypatch: pytest.MonkeyPatch, here: str) -> None:
    norm = np.linalg.norm

    def axis_norm(x, ord=None, axis=None, keepdims=False):  # with an axis: element-wise, allowed
        if axis is None:
            raise AssertionError("the robot path called np.linalg.norm without axis (BLAS ddot)")
        return norm(x, ord=ord, axis=axis, keepdims=keepdims)

    monkeypatch.setattr(np.linalg, "norm", axis_norm)
    # np.linalg.det stays: scipy's Rotation.from_matrix only checks its sign (a left-handed matrix
    # is refused); its bits never reach a result. The SVD it runs on a non-orthogonal matrix would.
    for name in ("inv", "solve", "pinv", "svd", "lstsq", "eig", "eigh", "cholesky", "qr"):
        monkeypatch.setattr(np.linalg, name, _refuse(f"np.linalg.{name}"))
    for name in ("dot", "vdot", "inner", "tensordot"):
        monkeypatch.setattr(np, name, _refuse(f"np.{name}"))
    assert episode_digest() == here


def _dispatched_features() -> list[str]:
    """The CPU features NumPy dispatches to on this machine (switched off in the child)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return [f for f in __cpu_dispatch__ if __cpu_features__.get(f)]


def test_the_episode_is_the_same_without_numpy_simd_dispatch(here: str) -> None:
    env = {
        **os.environ,
        "NPY_DISABLE_CPU_FEATURES": " ".join(_dispatched_features()),
        "PYTHONPATH": str(ROOT),
        "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"),
    }
    code = (
        "from numpy._core._multiarray_umath import __cpu_features__ as f\n"
        "import os\n"
        "off = os.environ['NPY_DISABLE_CPU_FEATURES'].split()\n"
        "assert not any(f[n] for n in off), off\n"
        "from tests.sim.test_portable_robot_path import episode_digest\n"
        "print(episode_digest())\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], cwd=ROOT, env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == here
