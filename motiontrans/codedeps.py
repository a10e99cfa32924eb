"""Which project files a stage's command runs: the code dependencies DVC must hash.

A stage's ``deps`` must cover every project module its command imports, or a change DVC does not
see leaves a stale artifact reported as up to date. The closure is found on the source text
(``ast``; nothing is imported), transitively, counting:

- ``import a.b`` and ``from a import b`` (``a.b`` may be a submodule), absolute and relative, at
  module level and inside functions;
- ``importlib.import_module("a.b")`` with a literal name;
- any string literal that names a project module (``"motiontrans.recording.reader"`` in a lazy
  export table, a registry of dotted paths): such a string is a promise to import it later.

The generated bucket pipelines (:mod:`motiontrans.pipelines`) take their code deps from
:func:`stage_code_deps`; the hand-written ``dvc.yaml`` is checked against it by
``tests/test_layout.py``.
"""

from __future__ import annotations

import ast
from collections.abc import Iterator
from functools import lru_cache
from pathlib import Path
from typing import TypeGuard

PROJECT_ROOT = Path(__file__).resolve().parents[1]
PROJECT_PACKAGES = ("motiontrans", "stages", "commands")
# Imported by every stage, but only docstrings and a version string: not worth a dependency.
TRIVIAL_PACKAGE_ROOTS = frozenset({"motiontrans/__init__.py", "stages/__init__.py", "commands/__init__.py"})


def module_name(path: Path, root: Path) -> str:
    parts = list(path.relative_to(root).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def _is_project(name: str) -> bool:
    return name.split(".", 1)[0] in PROJECT_PACKAGES


def _names_a_module(value: object) -> TypeGuard[str]:
    """A dotted name of the project: prose that happens to start with a package name is not."""
    return (
        isinstance(value, str)
        and _is_project(value)
        and all(part.isidentifier() for part in value.split("."))
    )


def _imported_by_name(node: ast.Call) -> str | None:
    """The literal module name of ``importlib.import_module("...")`` / ``import_module("...")``."""
    if not node.args:
        return None
    func = node.func
    named = (isinstance(func, ast.Attribute) and func.attr == "import_module") or (
        isinstance(func, ast.Name) and func.id == "import_module"
    )
    first = node.args[0]
    return first.value if named and isinstance(first, ast.Constant) and isinstance(first.value, str) else None


def imports(
    path: Path, root: Path = PROJECT_ROOT, *, literal_names: bool = True
) -> Iterator[tuple[str, int]]:
    """(absolute module name, line) of every import in a source file; ``from a import b`` yields
    ``a`` and ``a.b`` (``b`` may be a submodule); ``import_module("...")`` with a literal name
    counts, and with ``literal_names`` so does any string literal naming a project module (see the
    module docstring; the layout rules in ``tests/test_layout.py`` leave those out)."""
    tree = ast.parse(path.read_text(), filename=str(path))
    package = module_name(path, root).split(".")
    if path.name != "__init__.py":
        package = package[:-1]
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield alias.name, node.lineno
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package[: len(package) - node.level + 1]
                module = ".".join([*base, node.module] if node.module else base)
            else:
                module = node.module or ""
            yield module, node.lineno
            for alias in node.names:
                if alias.name != "*":
                    yield f"{module}.{alias.name}", node.lineno
        elif isinstance(node, ast.Call) and (name := _imported_by_name(node)) is not None:
            yield name, node.lineno
        elif literal_names and isinstance(node, ast.Constant) and _names_a_module(node.value):
            yield node.value, node.lineno


def module_file(name: str, root: Path = PROJECT_ROOT) -> Path | None:
    rel = Path(*name.split("."))
    for candidate in (root / rel.with_suffix(".py"), root / rel / "__init__.py"):
        if candidate.is_file():
            return candidate
    return None


def import_closure(module: str, root: Path = PROJECT_ROOT) -> frozenset[str]:
    """Project files (paths relative to ``root``) that ``module`` imports, transitively, itself and
    the parent packages included (importing ``a.b`` runs ``a/__init__.py``)."""
    return _closure(module, root.resolve())


@lru_cache(maxsize=64)
def _closure(module: str, root: Path) -> frozenset[str]:
    seen: set[str] = set()
    todo = [module]
    while todo:
        name = todo.pop()
        if name in seen or not _is_project(name):
            continue
        path = module_file(name, root)
        if path is None:
            continue
        seen.add(name)
        parts = name.split(".")
        todo += [".".join(parts[:i]) for i in range(1, len(parts))]
        todo += [m for m, _ in imports(path, root)]
    return frozenset(p.relative_to(root).as_posix() for n in seen if (p := module_file(n, root)) is not None)


def stage_code_files(stage_module: str, root: Path = PROJECT_ROOT) -> list[str]:
    """The files a stage module's command runs, less :data:`TRIVIAL_PACKAGE_ROOTS`, sorted."""
    return sorted(import_closure(stage_module, root) - TRIVIAL_PACKAGE_ROOTS)


def collapse(files: list[str], root: Path = PROJECT_ROOT) -> list[str]:
    """``files`` with every package folder whose ``.py`` files are all in ``files`` written as the
    folder (fewer deps for DVC to check; a file added to that folder is then a change too)."""
    chosen = set(files)
    folders = sorted({str(Path(f).parent) for f in files}, key=lambda d: (d.count("/"), d))
    covered: set[str] = set()
    out: list[str] = []
    for folder in folders:
        if any(folder == c or folder.startswith(c + "/") for c in covered):
            continue
        members = {p.relative_to(root).as_posix() for p in (root / folder).rglob("*.py")}
        top_level = folder in PROJECT_PACKAGES  # never the whole package: that is every stage's dep
        if members and members <= chosen and not top_level:
            covered.add(folder)
            out.append(folder)
    out += [f for f in files if not any(f.startswith(c + "/") for c in covered)]
    return sorted(out)


def stage_code_deps(stage_module: str, root: Path = PROJECT_ROOT) -> list[str]:
    """The code deps to write for a stage module: its closure, folders collapsed."""
    return collapse(stage_code_files(stage_module, root), root)
