"""A calibration's bytes do not depend on the CPU (issue 26: ``press_stapler-c00.json`` came out one
byte longer on an AMD Zen 4 machine).

Other CPUs are emulated on this one through the switches the libraries honour: OpenCV's
``OPENCV_CPU_DISABLE`` (here: its AVX-512 dispatch off, i.e. an AVX2 machine; below AVX2 OpenCV's
ChArUco corners do change, which is why AVX2 is the stated minimum), NumPy's
``NPY_DISABLE_CPU_FEATURES`` and OpenBLAS's ``OPENBLAS_CORETYPE`` (the kernel another vendor's CPU
gets: Haswell/Zen, or the SSE3-only Prescott). The same session is calibrated in child processes
under each and must give the same file, byte for byte, as here. Before the pose arithmetic was made
BLAS-free (:mod:`motiontrans.calibration.numerics`) the OpenBLAS kernels changed the result.
"""

from __future__ import annotations

import platform
from pathlib import Path

import pytest

from motiontrans.calibration import calibrate, write_calibration
from motiontrans.sim.calibration_session import record_calibration_session
from motiontrans.sim.camera import CameraIntrinsics
from tests.cpu_emulation import run_emulated

ROOT = Path(__file__).resolve().parents[2]
OPENCV_NO_AVX512 = "AVX512F,AVX512-COMMON,AVX512-SKX,AVX512-CLX"

pytestmark = pytest.mark.skipif(
    platform.machine().lower() not in {"x86_64", "amd64"}, reason="emulates x86-64 CPU features"
)

_CHILD = """
import sys
from pathlib import Path
import cv2
if sys.argv[3]:  # the limit took: no AVX-512 code path left dispatched ("*NAME" without "?")
    line = cv2.getCPUFeaturesLine().split()
    assert "*AVX512-SKX" not in line and "*AVX512-CLX" not in line, line
from motiontrans.calibration import calibrate, write_calibration
write_calibration(Path(sys.argv[2]), calibrate(Path(sys.argv[1])))
"""


# (name, environment): each an x86-64 machine with AVX2 that another user may have.
EMULATED = [
    (
        "opencv-avx2-openblas-haswell",
        {"OPENCV_CPU_DISABLE": OPENCV_NO_AVX512, "OPENBLAS_CORETYPE": "Haswell"},
    ),
    (
        "opencv-all-numpy-baseline-openblas-prescott",
        {"OPENBLAS_CORETYPE": "Prescott", "NPY_DISABLE_CPU_FEATURES": ""},
    ),
]


@pytest.fixture(scope="module")
def session(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, bytes]:
    folder = tmp_path_factory.mktemp("portable_cal")
    path = folder / "cal_portable.mcap"
    record_calibration_session(
        path, session_id="cal_portable", intrinsics=CameraIntrinsics.zed2_like(640, 360), seed=5, n_frames=5
    )
    out = write_calibration(folder / "here.json", calibrate(path))
    return path, out.read_bytes()


@pytest.mark.parametrize(("name", "limits"), EMULATED, ids=[n for n, _ in EMULATED])
def test_the_calibration_file_is_the_same_on_an_emulated_cpu(
    session: tuple[Path, bytes], tmp_path: Path, name: str, limits: dict[str, str]
) -> None:
    path, here = session
    out = tmp_path / f"{name}.json"
    run_emulated(_CHILD, [str(path), str(out), limits.get("OPENCV_CPU_DISABLE", "")], limits)
    assert out.read_bytes() == here, f"{name}: the calibration differs from this machine's"
