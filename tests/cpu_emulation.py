"""Running a stage's work in a child process as if on another x86-64 CPU: the environment
variables the libraries honour (OpenBLAS's kernel choice, OpenCV's and NumPy's CPU-feature
dispatch), shared by the portability tests of each stage."""

from __future__ import annotations

import os
import subprocess
import sys
from collections.abc import Mapping, Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def numpy_dispatched() -> str:
    """NumPy's dispatched CPU features on this machine (NPY_DISABLE_CPU_FEATURES turns them off)."""
    from numpy._core._multiarray_umath import __cpu_dispatch__, __cpu_features__

    return " ".join(f for f in __cpu_dispatch__ if __cpu_features__.get(f))


def run_emulated(
    code: str, args: Sequence[str], limits: Mapping[str, str]
) -> subprocess.CompletedProcess[str]:
    """``python -c code *args`` from the repository root under ``limits`` (an empty
    NPY_DISABLE_CPU_FEATURES: every feature NumPy dispatches here); asserts it exits 0."""
    env = {**os.environ, **limits, "PYTHONPATH": str(ROOT)}
    if "NPY_DISABLE_CPU_FEATURES" in limits and not limits["NPY_DISABLE_CPU_FEATURES"]:
        env["NPY_DISABLE_CPU_FEATURES"] = numpy_dispatched()
    child = subprocess.run(
        [sys.executable, "-c", code, *args], cwd=ROOT, env=env, capture_output=True, text=True, timeout=120
    )
    assert child.returncode == 0, child.stderr[-2000:]
    return child
