"""A retarget output's bytes do not depend on the CPU (issue 26), as for the calibration
(``tests/calibration/test_portable_calibration.py``, which says how other CPUs are emulated here).

A small human and a small robot session (the ``tests/stages/test_retarget.py`` factories) are
retargeted in child processes under OpenBLAS's Prescott (SSE3, no FMA) and Haswell kernels and
NumPy's baseline, and every written file must be byte-identical to this machine's. Before the
retarget arithmetic was made BLAS/LAPACK-free (``motiontrans.robots.portable``: pose products,
the solver's selection products, its small SPD inverses, quaternions without scipy's SVD) the
Prescott kernels changed every ``trajectory.parquet`` and the human ``facts.json``.
"""

from __future__ import annotations

import json
import platform
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from stages.retarget import run_retarget_batch
from tests.cpu_emulation import run_emulated
from tests.stages.test_retarget import (
    FAST,
    N_HUMAN,
    N_ROBOT,
    T_BASE_CAMERA,
    VR_TO_CAMERA,
    _facts,
    human_frames,
    robot_frames,
)

ROOT = Path(__file__).resolve().parents[2]

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in {"x86_64", "amd64"}, reason="emulates x86-64 CPU features"
)

_CHILD = """
import sys
from stages.retarget import run_retarget_batch
from tests.stages.test_retarget import FAST
run_retarget_batch(sys.argv[1], sys.argv[2], sys.argv[3], FAST)
"""

EMULATED = [
    ("openblas-prescott", {"OPENBLAS_CORETYPE": "Prescott"}),
    ("openblas-haswell-numpy-baseline", {"OPENBLAS_CORETYPE": "Haswell", "NPY_DISABLE_CPU_FEATURES": ""}),
]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path, dict[str, bytes]]:
    root = tmp_path_factory.mktemp("portable_ingest")
    human, _, _ = human_frames(N_HUMAN)
    robot, _, _ = robot_frames(N_ROBOT)
    for sid, table, facts in (
        ("h1", human, _facts("h1", "human", N_HUMAN)),
        ("r1", robot, _facts("r1", "robot", N_ROBOT, T_base_camera=T_BASE_CAMERA.tolist())),
    ):
        (root / sid).mkdir()
        pq.write_table(table, root / sid / "frames.parquet")
        (root / sid / "facts.json").write_text(json.dumps(facts))
    cal = root.parent / "cal01.json"
    cal.write_text(json.dumps({"format": "motiontrans.calibration", "session_id": "cal01", "passed": True,
                               "vr_to_camera": VR_TO_CAMERA.tolist()}))  # fmt: skip
    out = tmp_path_factory.mktemp("portable_here")
    run_retarget_batch(root, cal, out, FAST)
    return root, cal, _files(out)


@pytest.mark.parametrize(("name", "limits"), EMULATED, ids=[n for n, _ in EMULATED])
def test_the_retarget_files_are_the_same_on_an_emulated_cpu(
    sessions: tuple[Path, Path, dict[str, bytes]], tmp_path: Path, name: str, limits: dict[str, str]
) -> None:
    root, cal, here = sessions
    run_emulated(_CHILD, [str(root), str(cal), str(tmp_path / "out")], limits)
    there = _files(tmp_path / "out")
    assert sorted(there) == sorted(here) and len(here) == 4
    differ = [f for f in here if there[f] != here[f]]
    assert not differ, f"{name}: these retarget files differ from this machine's: {differ}"
