"""The robot side's import guarantee, checked in a child process whose imports of the heavy stack
raise (a meta-path finder), so it holds on any machine, with or without those packages installed:

- the contract and the robot side's loop (client, executor, loop, robot interface, real adapter)
  load numpy, msgpack and websockets and nothing else outside the standard library;
- the rollout recorder adds the recording format's writer, still without torch, mujoco or pinocchio;
- reading a policy config needs no torch.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]

HEAVY = ("torch", "mujoco", "pinocchio")
# What the core robot side may load beyond the standard library and motiontrans itself.
CORE_ALLOWED = ("msgpack", "numpy", "websockets")
CORE_MODULES = (
    "motiontrans.contract",
    "motiontrans.contract.types",
    "motiontrans.contract.poses",
    "motiontrans.contract.actions",
    "motiontrans.contract.wire",
    "motiontrans.contract.protocol",
    "motiontrans.contract.openpi",
    "motiontrans.contract.safety",
    "motiontrans.deploy.robot.client",
    "motiontrans.deploy.robot.executor",
    "motiontrans.deploy.robot.loop",
    "motiontrans.deploy.robot.robot",
    "motiontrans.deploy.robot.real",
)

_CHILD = """
import importlib, json, sys

blocked = set(sys.argv[1].split(","))


class Refuse:
    def find_spec(self, name, path=None, target=None):
        if name.split(".")[0] in blocked:
            raise ImportError(f"blocked import: {name}")
        return None


sys.meta_path.insert(0, Refuse())
before = {name.split(".")[0] for name in sys.modules}
failed = {}
for module in sys.argv[2].split(","):
    try:
        importlib.import_module(module)
    except ImportError as exc:
        failed[module] = str(exc)
new = {name.split(".")[0] for name in sys.modules} - before - set(sys.stdlib_module_names)
# Extension modules' private helpers (_cython_3_3_2, cython_runtime, ...) are not packages.
loaded = sorted(name for name in new if not name.startswith("_") and name != "cython_runtime")
print(json.dumps({"failed": failed, "loaded": loaded}))
"""


def _import_blocked(modules: tuple[str, ...], blocked: tuple[str, ...]) -> tuple[dict[str, str], list[str]]:
    """(module -> ImportError message for those that failed, the top-level non-stdlib modules the
    imports loaded)."""
    out = subprocess.run(
        [sys.executable, "-c", _CHILD, ",".join(blocked), ",".join(modules)],
        cwd=ROOT,
        env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"},
        capture_output=True,
        text=True,
        timeout=300,
        check=True,
    )
    result = json.loads(out.stdout)
    return dict(result["failed"]), list(result["loaded"])


def test_the_blocker_refuses_what_it_names() -> None:
    # The check below means something only if a blocked import really fails: the policy needs torch.
    failed, _ = _import_blocked(("motiontrans.policy.policy",), HEAVY)
    assert failed == {"motiontrans.policy.policy": "blocked import: torch"}


def test_core_robot_side_loads_numpy_msgpack_websockets_only() -> None:
    # Everything else a scientific install has is refused too: SciPy, OpenCV, pyarrow, MCAP, ...
    others = ("scipy", "cv2", "pyarrow", "polars", "mcap", "google", "foxglove_schemas_protobuf", "yaml")
    failed, loaded = _import_blocked(CORE_MODULES, HEAVY + others)
    assert failed == {}
    assert loaded == ["motiontrans", *CORE_ALLOWED]


def test_the_recorder_needs_no_torch_mujoco_or_pinocchio() -> None:
    failed, loaded = _import_blocked(("motiontrans.deploy.robot.recording",), (*HEAVY, "pyarrow", "polars"))
    assert failed == {}
    assert not set(HEAVY) & set(loaded)
    assert {"mcap", "google", "cv2"} <= set(loaded)  # the writer and the JPEG encoder are there


def test_a_policy_config_reads_without_torch() -> None:
    failed, loaded = _import_blocked(("motiontrans.policy.config",), HEAVY)
    assert failed == {}
    assert loaded == ["motiontrans", "yaml"]  # motiontrans.config reads params files
