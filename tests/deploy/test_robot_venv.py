"""Issue 27's "done when" for the robot side: the project installed (``--no-deps``) with the
``robot`` extra's requirements alone in a fresh venv, where ``import torch``, ``import mujoco`` and
``import pinocchio`` fail, drives a live ``serve-policy`` (started from the full environment on a
loopback port) through one executed chunk on a fake robot, and commands exactly what the
in-process path commands.

Kept fast: the venv has no pip of its own (this environment's pip installs into it with
``--python``), the wheel builds without isolation, and the requirements come from pip's usual
indexes and cache.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tomllib
from collections.abc import Iterator
from pathlib import Path

import pytest

from motiontrans.deploy.serve.local import LocalPolicy
from tests.deploy import robot_side
from tests.deploy.helpers import ServerProcess

ROOT = Path(__file__).resolve().parents[2]
PACKAGES = ("motiontrans", "stages", "commands", "flows")  # [tool.setuptools.packages.find]
INSTALL_TIMEOUT_S = 600  # a loaded 2-core machine; never a timing assertion


def _pip(*args: str) -> None:
    subprocess.run([sys.executable, "-m", "pip", "-q", *args], check=True, timeout=INSTALL_TIMEOUT_S)


def robot_requirements() -> list[str]:
    data = tomllib.loads((ROOT / "pyproject.toml").read_text())
    return list(data["project"]["optional-dependencies"]["robot"])


def _clean_env() -> dict[str, str]:
    # No PYTHONPATH: the venv must import the installed wheel, not this source tree.
    return {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}


@pytest.fixture(scope="module")
def robot_python(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    root = tmp_path_factory.mktemp("robot_venv")
    source = root / "source"  # a copy: the wheel build writes build/ and *.egg-info beside the code
    source.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy2(ROOT / name, source / name)
    for package in PACKAGES:
        shutil.copytree(ROOT / package, source / package, ignore=shutil.ignore_patterns("__pycache__"))
    _pip("wheel", "--no-deps", "--no-build-isolation", "--wheel-dir", str(root / "wheels"), str(source))
    (wheel,) = (root / "wheels").glob("motiontrans-*.whl")
    venv = root / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True, timeout=120)
    python = venv / "bin" / "python"
    _pip("--python", str(python), "install", "--no-deps", str(wheel))
    _pip("--python", str(python), "install", "-c", str(ROOT / "constraints.txt"), *robot_requirements())
    yield python
    shutil.rmtree(root, ignore_errors=True)  # a few hundred MB


def test_robot_extra_is_numpy_msgpack_websockets() -> None:
    assert [r.split(">")[0].split("=")[0] for r in robot_requirements()] == ["numpy", "msgpack", "websockets"]


@pytest.mark.slow
def test_the_robot_side_runs_a_served_chunk_without_torch(
    robot_python: Path, checkpoint: Path, local_policy: LocalPolicy
) -> None:
    for name in ("torch", "mujoco", "pinocchio"):
        probe = subprocess.run(
            [str(robot_python), "-c", f"import {name}"], env=_clean_env(), capture_output=True, text=True
        )
        assert probe.returncode == 1
        assert f"ModuleNotFoundError: No module named '{name}'" in probe.stderr
    server = ServerProcess(checkpoint)
    try:
        client = subprocess.run(
            [str(robot_python), str(Path(robot_side.__file__)), server.url],
            env=_clean_env(),
            cwd=robot_python.parents[1],
            capture_output=True,
            text=True,
            timeout=300,
        )
    finally:
        server.proc.terminate()
        server.wait()
    assert client.returncode == 0, client.stderr
    served = json.loads(client.stdout)
    assert served["heavy_loaded"] == []
    assert Path(served["motiontrans_file"]).is_relative_to(robot_python.parents[1])  # the installed wheel
    assert served["plans"] == [0] and served["hold_ticks"] == 0
    assert len(served["commands"]) == robot_side.TICKS
    expected = robot_side.run(local_policy)  # the same robot and seed, the model in this process
    assert served["commands"] == expected["commands"]  # bit for bit: the chunk the server computed
    assert served["commands"][-1] != served["commands"][0]  # the chunk moved the arm
