"""The package layout's import rules, checked on the source text (``ast``; nothing is imported).

- ``motiontrans/`` never imports ``tests``;
- pipeline code does not depend on the simulator: nothing under ``motiontrans/`` outside
  ``motiontrans/sim/``, ``motiontrans/evaluate/`` (it scores rollouts by the tasks' rubrics) and
  ``motiontrans/testing/`` imports ``motiontrans.sim``, nor do ``flows/`` or ``stages/`` except the
  stages that drive the simulator (:data:`SIM_STAGES`);
- ``motiontrans.testing`` (factories for tests and benches) is imported by no other module of
  ``motiontrans/``, ``stages/`` or ``flows/``;
- every ``dvc.yaml`` stage lists as code dependencies all project modules its command's stage module
  imports, transitively (function-level imports included), and only existing paths.

Imports are found at module level and inside functions, absolute and relative, plus
``importlib.import_module("...")`` with a literal name.
"""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest
import yaml

from motiontrans import codedeps
from motiontrans.buckets import PIPELINES_DIR
from motiontrans.codedeps import TRIVIAL_PACKAGE_ROOTS, import_closure
from motiontrans.index import load_index
from motiontrans.pipelines import render_pipelines

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "motiontrans"
# Stages that exist to drive the simulator (the only stage modules allowed to import motiontrans.sim).
SIM_STAGES = frozenset({"stages/synth.py", "stages/evaluate.py"})
CODE_ROOTS = ("motiontrans/", "stages/", "commands/")


def imports(path: Path, root: Path = ROOT) -> Iterator[tuple[str, int]]:
    """The imports the layout rules look at: real imports and ``import_module`` with a literal name
    (``motiontrans.codedeps.imports`` without its string-literal rule)."""
    return codedeps.imports(path, root, literal_names=False)


def _within(module: str, package: str) -> bool:
    return module == package or module.startswith(package + ".")


def _sources(*folders: str) -> list[Path]:
    return sorted(p for folder in folders for p in (ROOT / folder).rglob("*.py"))


def _rel(path: Path, root: Path = ROOT) -> str:
    return path.relative_to(root).as_posix()


def violations(
    paths: list[Path], package: str, allowed: frozenset[str] = frozenset(), root: Path = ROOT
) -> list[str]:
    """``file:line: imports <module>`` for each import of ``package`` from a file not in ``allowed``
    (paths relative to ``root``; a folder allows everything under it)."""

    def is_allowed(rel: str) -> bool:
        return any(rel == a or rel.startswith(a.rstrip("/") + "/") for a in allowed)

    out = []
    for path in paths:
        rel = _rel(path, root)
        if is_allowed(rel):
            continue
        seen: set[int] = set()
        for module, line in imports(path, root):
            if _within(module, package) and line not in seen:
                seen.add(line)
                out.append(f"{rel}:{line}: imports {module}")
    return out


def test_package_never_imports_tests():
    found = violations(_sources("motiontrans"), "tests")
    assert not found, "motiontrans/ must not import tests:\n" + "\n".join(found)


def test_pipeline_does_not_import_the_simulator():
    allowed = frozenset(
        {
            "motiontrans/sim/",
            "motiontrans/evaluate/",
            "motiontrans/testing/",
            *SIM_STAGES,
        }
    )
    found = violations(_sources("motiontrans", "stages", "flows"), "motiontrans.sim", allowed)
    assert not found, "pipeline code must not depend on motiontrans.sim:\n" + "\n".join(found)


def test_the_robot_side_imports_only_the_contract_and_below():
    """No upward arrow from deploy (evaluation, the simulator, training); the contract and the robot
    side import no policy, and the contract nothing of the project but errors and registry."""
    deploy = _sources("motiontrans/deploy")
    robot = _sources("motiontrans/deploy/robot", "motiontrans/contract")
    found = [
        *violations(deploy, "motiontrans.evaluate"),
        *violations(deploy, "motiontrans.sim"),
        *violations(deploy, "motiontrans.train"),
        *violations(robot, "motiontrans.policy"),
        *violations(robot, "motiontrans.deploy.serve"),
        *violations(robot, "motiontrans.dataset"),
        *violations(robot, "motiontrans.geometry"),
    ]
    assert not found, "deploy imports upwards, or the robot side imports the model:\n" + "\n".join(found)
    contract_imports = {
        ".".join(module.split(".")[:2])
        for path in _sources("motiontrans/contract")
        for module, _ in imports(path)
        if _within(module, "motiontrans") and not _within(module, "motiontrans.contract")
    }
    assert contract_imports == {"motiontrans.errors", "motiontrans.registry"}


def test_testing_factories_stay_out_of_the_pipeline():
    allowed = frozenset({"motiontrans/testing/"})
    found = violations(_sources("motiontrans", "stages", "flows"), "motiontrans.testing", allowed)
    assert not found, "only tests and benches may import motiontrans.testing:\n" + "\n".join(found)


@pytest.mark.parametrize(
    ("path", "source", "expected"),
    [
        (
            "motiontrans/a.py",
            "from motiontrans.sim.scenes import SCENES\n",
            "1: imports motiontrans.sim.scenes",
        ),
        (
            "motiontrans/a.py",
            "import os\n\n\ndef f():\n    import motiontrans.sim.world\n",
            "5: imports motiontrans.sim.world",
        ),
        ("motiontrans/a.py", "from motiontrans import sim\n", "1: imports motiontrans.sim"),
        ("motiontrans/retarget/a.py", "from ..sim import props\n", "1: imports motiontrans.sim"),
        (
            "motiontrans/a.py",
            "import importlib\nimportlib.import_module('motiontrans.sim')\n",
            "2: imports motiontrans.sim",
        ),
        ("motiontrans/a.py", "from motiontrans import simulation\nimport motiontrans.simx\n", None),
        ("motiontrans/sim/a.py", "from motiontrans.sim import props\n", None),
    ],
)
def test_a_violation_names_its_file_and_line(tmp_path, path, source, expected):
    bad = tmp_path / path
    bad.parent.mkdir(parents=True)
    bad.write_text(source)
    found = violations([bad], "motiontrans.sim", frozenset({"motiontrans/sim/"}), root=tmp_path)
    assert found == ([] if expected is None else [f"{path}:{expected}"])


# ----------------------------------------------------------------------------------------------
# dvc.yaml code dependencies


# The default target, the dvc.yaml files of stages kept out of it, and the generated pipelines of
# the session buckets (all their stages set wdir to the repository root, so that their paths read
# like the default target's).
DVC_FILES = (
    "dvc.yaml",
    "exports/dvc.yaml",
    "experiments/dvc.yaml",
    *sorted(p.relative_to(ROOT).as_posix() for p in (ROOT / PIPELINES_DIR).glob("*/dvc.yaml")),
)


def _stages() -> list[tuple[str, dict]]:
    stages = []
    for rel in DVC_FILES:
        document = yaml.safe_load((ROOT / rel).read_text())
        for name, stage in document["stages"].items():
            body = stage.get("do", stage)
            wdir = (ROOT / rel).parent / body.get("wdir", ".")
            assert wdir.resolve() == ROOT, f"{rel}: stage {name} needs wdir set to the repository root"
            stages.append((name if rel == "dvc.yaml" else f"{rel}:{name}", body))
    return stages


def uncovered_imports(module: str, deps: list[str], root: Path = ROOT) -> list[str]:
    """Project files ``module`` imports (transitively) that no entry of ``deps`` covers."""
    closure = import_closure(module, root) - TRIVIAL_PACKAGE_ROOTS
    return sorted(p for p in closure if not _covered(p, deps))


def _covered(path: str, deps: list[str]) -> bool:
    return any(path == d or path.startswith(d.rstrip("/") + "/") for d in deps)


@pytest.mark.parametrize(("name", "body"), _stages(), ids=[name for name, _ in _stages()])
def test_dvc_code_deps_cover_what_each_stage_imports(name, body):
    command = body["cmd"].split()
    assert command[0] == "motiontrans", f"{name}: not a motiontrans command"
    module = "stages." + command[1].replace("-", "_")
    deps = [d for d in body.get("deps", []) if isinstance(d, str) and d.startswith(CODE_ROOTS)]
    closure = import_closure(module) - TRIVIAL_PACKAGE_ROOTS
    missing = uncovered_imports(module, deps)
    assert not missing, f"dvc.yaml stage {name}: add to deps (imported by {module}):\n" + "\n".join(missing)
    gone = [d for d in deps if not (ROOT / d).exists()]
    assert not gone, f"dvc.yaml stage {name}: deps that do not exist: {gone}"
    unused = [d for d in deps if not any(_covered(p, [d]) for p in closure)]
    assert not unused, f"dvc.yaml stage {name}: deps {module} does not import: {unused}"


def test_stages_match_dvc_yaml_one_to_one():
    """Every module of stages/ (but the shared helpers) runs one dvc.yaml stage, and every dvc.yaml
    stage runs a module of stages/; the other commands live in commands/."""
    run_by_dvc = {"stages/" + body["cmd"].split()[1].replace("-", "_") + ".py" for _, body in _stages()}
    modules = {_rel(p) for p in _sources("stages")} - {"stages/__init__.py", "stages/common.py"}
    assert modules == run_by_dvc, (
        f"not a dvc.yaml stage (move to commands/): {sorted(modules - run_by_dvc)}; "
        f"dvc.yaml runs a command outside stages/: {sorted(run_by_dvc - modules)}"
    )


def test_a_stage_importing_an_uncovered_module_is_caught(tmp_path):
    """The deps check on a small tree: a lazy import by string and a function-level import count."""
    for rel, text in {
        "motiontrans/__init__.py": "",
        "motiontrans/a.py": "def f():\n    from motiontrans import b\n",
        "motiontrans/b.py": "_LAZY = {'x': 'motiontrans.c'}\n",
        "motiontrans/c.py": "",
        "stages/__init__.py": "",
        "stages/s.py": "from motiontrans.a import f\n",
    }.items():
        (tmp_path / rel).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / rel).write_text(text)
    assert uncovered_imports("stages.s", ["stages/s.py", "motiontrans/a.py"], tmp_path) == [
        "motiontrans/b.py",
        "motiontrans/c.py",
    ]
    assert uncovered_imports("stages.s", ["stages/s.py", "motiontrans"], tmp_path) == []


def test_committed_bucket_pipelines_are_what_the_index_writes():
    """pipelines/sessions/ is generated from sessions.yaml; stale files (a stage that gained an
    import, an edited list) mean `motiontrans index` was not rerun."""
    expected = render_pipelines(load_index(ROOT / "sessions.yaml"))
    found = {
        p.relative_to(ROOT).as_posix(): p.read_bytes()
        for p in (ROOT / PIPELINES_DIR).glob("*/*.yaml")
        if p.name != "dvc.lock"
    }
    assert sorted(found) == sorted(expected), "run: motiontrans index data/raw --out sessions.yaml"
    stale = [rel for rel in expected if found[rel] != expected[rel]]
    assert not stale, f"stale (run: motiontrans index data/raw --out sessions.yaml): {stale}"


def test_the_version_written_into_outputs_is_the_package_version():
    import tomllib

    from motiontrans.version import __version__

    assert __version__ == tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["version"]
    # the package root carries no version: every stage imports it, so it is no stage's dependency
    assert "__version__ =" not in (ROOT / "motiontrans" / "__init__.py").read_text()
