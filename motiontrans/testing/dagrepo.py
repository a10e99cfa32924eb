"""Throw-away git + DVC repositories running the project's real ``dvc.yaml``, for DAG tests and benches.

A repo made by :func:`create_repo` holds copies of ``dvc.yaml`` (without the ``synth`` stage: these
repos bring their own raw sessions), ``params.yaml`` and the package folders that ``dvc.yaml`` and
the session buckets' pipelines list as code dependencies (so their hashes resolve), an empty raw
store ``data/raw/sessions/``, the session index ``sessions.yaml`` and, once sessions are indexed,
their bucket pipelines (``pipelines/sessions/<bucket>/``, written by the index). Stage commands
run the installed ``motiontrans`` of this project's virtual environment; the copied package
folders are only hashed.

After a killed ``dvc repro`` (``kill -9``, OOM, power loss) tests do what a user does,
``motiontrans recover``: :func:`motiontrans.recovery.recover`.
"""

from __future__ import annotations

import json
import os
import re
import shutil
import subprocess
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from motiontrans.vcs import command_env

PROJECT_ROOT = Path(__file__).resolve().parents[2]
RAW_DIR = "data/raw/sessions"  # where ingested sessions live (docs/pipeline.md)
INDEX_FILE = "sessions.yaml"
# Not run in these repos: the simulated sessions (they bring their own), and the model half (its
# stages have tests of their own; their params name the embedded default's tasks).
EXCLUDED_STAGES = frozenset(
    {"synth", "train", "finetune", "evaluate_scripted", "evaluate_replay", "evaluate_labels", "evaluate"}
)
# Python bytecode (the project's .dvcignore has no patterns yet): ``__pycache__`` inside a code
# dependency would otherwise change its hash whenever Python writes or updates bytecode.
DVCIGNORE = "__pycache__/\n*.pyc\n"
RUNNING_STAGE = re.compile(r"^Running stage '([^']+)'", re.MULTILINE)


def dvc_env(extra: dict[str, str] | None = None) -> dict[str, str]:
    """Environment for DVC and the stage commands: the project's (:func:`motiontrans.vcs.command_env`),
    with headless rendering."""
    return command_env({"MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl"), **(extra or {})})


def run(
    repo: Path, *args: str, check: bool = True, timeout: float | None = None
) -> subprocess.CompletedProcess[str]:
    """Run a command in ``repo`` with :func:`dvc_env`; stdout and stderr together in ``stdout``."""
    proc = subprocess.run(
        list(args),
        cwd=repo,
        env=dvc_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        timeout=timeout,
        check=False,
    )
    if check and proc.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed in {repo} (exit {proc.returncode}):\n{proc.stdout}")
    return proc


def dvc(
    repo: Path, *args: str, check: bool = True, timeout: float | None = None
) -> subprocess.CompletedProcess[str]:
    return run(repo, "dvc", *args, check=check, timeout=timeout)


# ----------------------------------------------------------------------------------------------
# Creating a repo


def dag_document(project: Path = PROJECT_ROOT) -> dict[str, Any]:
    """The project's ``dvc.yaml`` without :data:`EXCLUDED_STAGES`."""
    document = yaml.safe_load((project / "dvc.yaml").read_text())
    document["stages"] = {k: v for k, v in document["stages"].items() if k not in EXCLUDED_STAGES}
    return document


CODE_ROOTS = ("motiontrans/", "stages/")


# The stage modules the session buckets' pipelines run (motiontrans.pipelines).
BUCKET_STAGE_MODULES = ("stages.calibrate", "stages.ingest", "stages.retarget", "stages.prepare")


def code_deps(document: dict[str, Any]) -> list[str]:
    """Dependencies of the stages that are project code (``motiontrans/...``, ``stages/...``): those
    of ``document`` and of the bucket pipelines the index will write."""
    from motiontrans.codedeps import stage_code_deps

    deps: set[str] = {d for m in BUCKET_STAGE_MODULES for d in stage_code_deps(m)}
    for stage in document["stages"].values():
        body = stage.get("do", stage)
        deps.update(d for d in body.get("deps", []) if isinstance(d, str) and d.startswith(CODE_ROOTS))
    return sorted(deps)


def is_per_session(body: dict[str, Any]) -> bool:
    """A ``foreach``/``matrix`` stage (one instance per session) rather than an aggregate."""
    return "foreach" in body or "matrix" in body


def _paths(entries: Iterable[Any]) -> list[str]:
    """Paths of a deps/outs/metrics/plots list (entries are strings or one-key mappings)."""
    out: list[str] = []
    for entry in entries:
        out.extend([entry] if isinstance(entry, str) else list(entry))
    return out


def stage_outputs(body: dict[str, Any]) -> list[str]:
    return [p for key in ("outs", "metrics", "plots") for p in _paths(body.get(key, []))]


def aggregate_stages(document: dict[str, Any]) -> list[str]:
    """The aggregate (non-foreach) stages in dependency order (a stage after those whose outputs
    it depends on), ties in dvc.yaml order."""
    bodies = {k: v for k, v in document["stages"].items() if not is_per_session(v)}

    def under(dep: str, out: str) -> bool:
        return dep == out or dep.startswith(out.rstrip("/") + "/")

    needs = {
        k: {
            other
            for other, ob in bodies.items()
            if other != k and any(under(d, o) for d in _paths(v.get("deps", [])) for o in stage_outputs(ob))
        }
        for k, v in bodies.items()
    }
    ordered: list[str] = []
    while len(ordered) < len(bodies):
        ready = [k for k in bodies if k not in ordered and needs[k] <= set(ordered)]
        if not ready:
            raise ValueError(f"dependency cycle among aggregate stages {sorted(set(bodies) - set(ordered))}")
        ordered.append(ready[0])
    return ordered


def copy_code(project: Path, repo: Path, paths: Iterable[str]) -> None:
    """Copy the code dependencies (files or folders, no bytecode) from ``project`` into ``repo``."""
    ignore = shutil.ignore_patterns("__pycache__", "*.pyc")
    for rel in paths:
        src, dst = project / rel, repo / rel
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.is_dir():
            if dst.exists():
                shutil.rmtree(dst)
            shutil.copytree(src, dst, ignore=ignore)
        else:
            shutil.copy2(src, dst)


def init_repo(repo: Path) -> Path:
    """``git init`` + ``dvc init`` in ``repo``, set up for throw-away use: a committer identity, no
    analytics or update checks, bytecode ignored by DVC, and DVC's per-repo site cache (its hash and
    index databases) inside the repo instead of /var/tmp."""
    gitignore = repo / ".gitignore"
    lines = gitignore.read_text().splitlines() if gitignore.exists() else []
    gitignore.write_text("\n".join([*lines, "/.dvc-site-cache/"]) + "\n")
    run(repo, "git", "init", "-q", "-b", "main")
    run(repo, "git", "config", "user.email", "dag@example.invalid")
    run(repo, "git", "config", "user.name", "motiontrans dag harness")
    dvc(repo, "init", "-q")
    (repo / ".dvcignore").write_text(DVCIGNORE)
    dvc(repo, "config", "--local", "core.site_cache_dir", str((repo / ".dvc-site-cache").resolve()))
    dvc(repo, "config", "core.analytics", "false")
    dvc(repo, "config", "core.check_update", "false")
    return repo


def create_repo(repo: Path, *, project: Path = PROJECT_ROOT, git_commit: bool = True) -> Path:
    """Make ``repo`` (must not exist or be empty) a git + DVC repo running the project's DAG."""
    repo = Path(repo)
    repo.mkdir(parents=True, exist_ok=True)
    if any(repo.iterdir()):
        raise FileExistsError(f"{repo} is not empty")
    document = dag_document(project)
    (repo / "dvc.yaml").write_text(
        "# Copied from the project's dvc.yaml by motiontrans.testing.dagrepo (stages "
        f"{', '.join(sorted(EXCLUDED_STAGES))} removed).\n" + yaml.safe_dump(document, sort_keys=False)
    )
    shutil.copy2(project / "params.yaml", repo / "params.yaml")
    copy_code(project, repo, code_deps(document))
    (repo / RAW_DIR).mkdir(parents=True)
    init_repo(repo)
    write_index(repo)
    if git_commit:
        commit(repo, "empty DAG repo")
    return repo


def write_index(repo: Path, *, in_process: bool = False) -> dict[str, Any]:
    """(Re)write ``sessions.yaml`` from the raw store: ``motiontrans index data/raw --out sessions.yaml``
    (or the same function in this process: what the CLI calls, without the start-up cost)."""
    if in_process:
        from motiontrans.index import write_index as _write_index

        return _write_index(repo / "data/raw", repo / INDEX_FILE)
    run(repo, "motiontrans", "index", "data/raw", "--out", INDEX_FILE)
    return load_index(repo)


def load_index(repo: Path) -> dict[str, Any]:
    from motiontrans.index import load_index as _load

    return _load(repo / INDEX_FILE)


def commit(repo: Path, message: str) -> None:
    """``git add -A && git commit`` (the index and dvc.lock are the versioned dataset state)."""
    run(repo, "git", "add", "-A")
    run(repo, "git", "commit", "-q", "--allow-empty", "-m", message)


# ----------------------------------------------------------------------------------------------
# Running it


@dataclass(frozen=True)
class ReproResult:
    returncode: int
    output: str
    stages_run: tuple[str, ...]  # in the order DVC ran them


def stages_run(output: str) -> tuple[str, ...]:
    """The stages a ``dvc repro`` output says it ran (``Running stage '<name>':``)."""
    return tuple(RUNNING_STAGE.findall(output))


def repro(
    repo: Path, *targets: str, check: bool = True, timeout: float | None = None, extra: Sequence[str] = ()
) -> ReproResult:
    proc = dvc(repo, "repro", *extra, *targets, check=check, timeout=timeout)
    return ReproResult(proc.returncode, proc.stdout, stages_run(proc.stdout))


def status_clean(repo: Path) -> tuple[bool, str]:
    """(whether ``dvc status`` reports nothing to do, its output)."""
    proc = dvc(repo, "status", "--json")
    text = proc.stdout.strip()
    try:
        start = text.index("{")
        data = json.loads(text[start : text.rindex("}") + 1])
    except ValueError:
        return False, text
    return data == {}, text


def start_repro(repo: Path, *targets: str) -> subprocess.Popen[str]:
    """``dvc repro`` in its own process group (so the whole tree can be killed at once)."""
    return subprocess.Popen(
        ["dvc", "repro", *targets],
        cwd=repo,
        env=dvc_env(),
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        start_new_session=True,
    )


# ----------------------------------------------------------------------------------------------
# Comparing outputs


def tree_digest(root: Path) -> dict[str, str]:
    """{relative path: sha256} of every file under ``root`` (for byte-identity checks)."""
    import hashlib

    root = Path(root)
    return {
        str(p.relative_to(root)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }
