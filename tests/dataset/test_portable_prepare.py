"""The prepared episodes and the shards (slowdown interpolation, crop/resize/JPEG through OpenCV,
the normalisation stats) do not depend on the CPU (issue 26), as for the calibration and the
retargeting (``tests/calibration/test_portable_calibration.py`` says how other CPUs are emulated).

Three small sessions (two human ones, slowed down 2.25x, and a robot one) are prepared and
sharded here and in child processes under OpenCV's AVX2 cap with OpenBLAS's Haswell kernels, and
under NumPy's baseline with OpenBLAS's Prescott kernels; every file must be byte-identical.
"""

from __future__ import annotations

import platform
from pathlib import Path

import pytest

from motiontrans.testing.dataset import write_session
from tests.calibration.test_portable_calibration import OPENCV_NO_AVX512
from tests.cpu_emulation import run_emulated

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in {"x86_64", "amd64"}, reason="emulates x86-64 CPU features"
)

SESSIONS = (
    ("h-a", "human", "pick_cup", 26),
    ("h-b", "human", "wipe_table", 19),
    ("r-a", "robot", "pick_cup", 21),
)

_CHILD = """
import sys
from pathlib import Path
from motiontrans.dataset.prepare import prepare_session, write_prepared
from motiontrans.dataset.shards import ShardsConfig, build_shards
from tests.dataset.conftest import SMALL
root, out = Path(sys.argv[1]), Path(sys.argv[2])
dirs = []
for sid in sys.argv[3:]:
    episode = prepare_session(root / "ingest" / sid, root / "retarget" / sid, SMALL)
    write_prepared(episode, out / "prepared" / sid)
    dirs.append(out / "prepared" / sid)
build_shards(dirs, out / "shards", ShardsConfig())
"""

EMULATED = [
    (
        "opencv-avx2-openblas-haswell",
        {"OPENCV_CPU_DISABLE": OPENCV_NO_AVX512, "OPENBLAS_CORETYPE": "Haswell"},
    ),
    ("numpy-baseline-openblas-prescott", {"OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": ""}),
]


def _files(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


@pytest.fixture(scope="module")
def sessions(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, dict[str, bytes]]:
    root = tmp_path_factory.mktemp("portable_prepare")
    for seed, (sid, kind, task, n) in enumerate(SESSIONS):
        write_session(root / "ingest", root / "retarget", sid, kind=kind, task=task, n_frames=n, seed=seed)
    here = tmp_path_factory.mktemp("portable_prepare_here")
    run_emulated(_CHILD, [str(root), str(here), *(s[0] for s in SESSIONS)], {})
    return root, _files(here)


@pytest.mark.parametrize(("name", "limits"), EMULATED, ids=[n for n, _ in EMULATED])
def test_prepared_episodes_and_shards_are_the_same_on_an_emulated_cpu(
    sessions: tuple[Path, dict[str, bytes]], tmp_path: Path, name: str, limits: dict[str, str]
) -> None:
    root, here = sessions
    run_emulated(_CHILD, [str(root), str(tmp_path), *(s[0] for s in SESSIONS)], limits)
    there = _files(tmp_path)
    assert sorted(there) == sorted(here)
    assert any(f.startswith("prepared/h-a/") for f in here) and any(f.startswith("shards/") for f in here)
    differ = [f for f in here if there[f] != here[f]]
    assert not differ, f"{name}: these files differ from this machine's: {differ}"
