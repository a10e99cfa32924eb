"""The DVC pipeline's stages, resolved by DVC itself, for running the per-session ones elsewhere.

:func:`dvc_stage_plan` reads ``dvc.yaml`` through DVC's own loader and says which per-session
(``foreach``) stages are stale, in dependency order; :func:`run_stage_job` runs one the way
``dvc repro`` would; :func:`dvc_commit` records the results in ``dvc.lock``. ``flows/rebuild.py``
composes them on Dask.
"""

from __future__ import annotations

import bisect
import os
import shutil
import subprocess
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from motiontrans.buckets import PIPELINES_DIR
from motiontrans.errors import MotionTransError
from motiontrans.vcs import CommandFailedError, command_env, run_command


class StageJobError(MotionTransError):
    """A stage ran but did not write what ``dvc.yaml`` says it writes."""


@dataclass(frozen=True)
class StageJob:
    """One resolved ``dvc.yaml`` stage (``ingest@<id>``), as DVC itself would run it."""

    address: str
    commands: tuple[str, ...]  # run in order, each through the shell, in ``wdir``
    wdir: str
    deps: tuple[str, ...]  # absolute paths
    outs: tuple[str, ...]  # absolute paths
    persist: tuple[bool, ...]  # per out: DVC keeps persistent outs before running
    upstream: tuple[str, ...] = ()  # addresses of the planned jobs whose outs it depends on


def is_foreach_stage(address: str) -> bool:
    """Per-session stages: those of a session bucket's pipeline
    (``pipelines/sessions/<bucket>/dvc.yaml:<name>``, see :mod:`motiontrans.pipelines`) and any
    that ``foreach`` generated (``name@key``)."""
    return "@" in address or address.startswith(PIPELINES_DIR + "/")


def stage_name(address: str) -> str:
    """``ingest`` of ``ingest@<id>`` and of ``pipelines/sessions/b0000/dvc.yaml:ingest``."""
    return address.split("@", 1)[0].rsplit(":", 1)[-1]


@dataclass(frozen=True)
class StagePlan:
    """What a distributed rebuild has to do.

    ``prelude``: stale stages that are not per-session but that planned per-session stages depend
    on (e.g. the simulator's ``synth``); run them first (``dvc repro <prelude>``) and plan again.
    ``jobs``: the per-session stages, in dependency order.
    """

    jobs: tuple[StageJob, ...]
    prelude: tuple[str, ...] = ()


def dvc_stage_plan(repo: Path, names: Sequence[str] | None = None, *, only_stale: bool = True) -> StagePlan:
    """The per-session stages to run, in dependency order, with their upstream links.

    Reads the pipeline through DVC's own loader (``vars``/``foreach`` resolved exactly as
    ``dvc repro`` resolves them). ``names`` limits it to those stage names (the part before
    ``@``); default every foreach stage. With ``only_stale``, a stage is planned when
    ``dvc status`` reports it changed or any stage it depends on (transitively) is stale.
    """
    from dvc.repo import Repo

    root = Path(repo).resolve()
    with Repo(str(root)) as dvc:
        stages = [s for s in dvc.index.stages if not s.is_data_source and s.cmd]
        status = dvc.status() if only_stale else {}
    # DVC's own ``addressing`` is relative to the current directory; ours to the repo root (what
    # ``dvc commit`` run there expects).
    address_of = {id(s): _address(s, root) for s in stages}
    changed = {address_of[id(s)] for s in stages if s.addressing in status or not only_stale}
    producer: dict[str, str] = {}
    for stage in stages:
        for out in stage.outs:
            producer[str(out.fs_path)] = address_of[id(stage)]
    out_paths = sorted(producer)

    def producers_of(path: str) -> set[str]:
        """Stages whose out is ``path``, a folder above it, or a path inside it (O(log n) each)."""
        found = set()
        probe = Path(path)
        for candidate in (probe, *probe.parents):
            if str(candidate) in producer:
                found.add(producer[str(candidate)])
        prefix = path.rstrip(os.sep) + os.sep
        at = bisect.bisect_left(out_paths, prefix)
        while at < len(out_paths) and out_paths[at].startswith(prefix):
            found.add(producer[out_paths[at]])
            at += 1
        return found

    def upstream_of(stage: Any) -> set[str]:
        found: set[str] = set()
        for dep in stage.deps:
            found |= producers_of(str(dep.fs_path))
        found.discard(address_of[id(stage)])
        return found

    ups = {address_of[id(s)]: upstream_of(s) for s in stages}
    order = _topological([address_of[id(s)] for s in stages], ups)
    stale: set[str] = set()
    for address in order:
        if address in changed or ups[address] & stale:
            stale.add(address)
    by_address = {address_of[id(s)]: s for s in stages}

    def wanted(address: str) -> bool:
        if not is_foreach_stage(address) or address not in stale:
            return False
        return names is None or stage_name(address) in names

    planned = [a for a in order if wanted(a)]
    planned_set = set(planned)
    jobs = []
    for address in planned:
        stage = by_address[address]
        commands = stage.cmd if isinstance(stage.cmd, list) else [stage.cmd]
        jobs.append(
            StageJob(
                address=address,
                commands=tuple(str(c) for c in commands),
                wdir=str(stage.wdir),
                deps=tuple(str(d.fs_path) for d in stage.deps),
                outs=tuple(str(o.fs_path) for o in stage.outs),
                persist=tuple(bool(getattr(o, "persist", False)) for o in stage.outs),
                upstream=tuple(sorted(ups[address] & planned_set)),
            )
        )
    ancestors: set[str] = set()
    frontier = list(planned)
    while frontier:
        for up in ups[frontier.pop()]:
            if up not in ancestors:
                ancestors.add(up)
                frontier.append(up)
    prelude = [a for a in order if a in ancestors and a in stale and not is_foreach_stage(a)]
    return StagePlan(tuple(jobs), tuple(prelude))


def _address(stage: Any, root: Path) -> str:
    dvcfile = os.path.relpath(Path(stage.dvcfile.path).resolve(), root)
    return stage.name if dvcfile == "dvc.yaml" else f"{dvcfile}:{stage.name}"


def _topological(nodes: Sequence[str], ups: Mapping[str, set[str]]) -> list[str]:
    """Stable topological order (upstream first); DVC has already rejected cycles."""
    done: set[str] = set()
    order: list[str] = []

    def visit(node: str) -> None:
        if node in done:
            return
        done.add(node)
        for up in sorted(ups.get(node, ())):
            visit(up)
        order.append(node)

    for node in nodes:
        visit(node)
    return order


def run_stage_job(job: StageJob) -> dict[str, Any]:
    """Run one stage's command(s) like ``dvc repro`` would: outs removed first, then checked.

    The stage functions write atomically, so a killed job leaves no half output; DVC does not know
    about the result until :func:`dvc_commit` records it.
    """
    import socket
    import time

    for out, persist in zip(job.outs, job.persist, strict=True):
        path = Path(out)
        if persist:
            continue
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        elif path.exists() or path.is_symlink():
            path.unlink()
    start = time.monotonic()
    for command in job.commands:
        done = subprocess.run(
            command, shell=True, cwd=job.wdir, env=command_env(), capture_output=True, text=True, check=False
        )
        if done.returncode != 0:
            raise CommandFailedError([command], done.returncode, done.stdout + done.stderr)
    missing = [o for o in job.outs if not Path(o).exists()]
    if missing:
        raise StageJobError(f"stage {job.address} did not write {', '.join(missing)}")
    return {
        "address": job.address,
        "seconds": round(time.monotonic() - start, 3),
        "host": socket.gethostname(),
        "pid": os.getpid(),
    }


def dvc_commit(repo: Path, addresses: Sequence[str], *, batch: int = 100) -> None:
    """Record the outputs of stages run outside ``dvc repro`` in ``dvc.lock`` (and the cache),
    so the next ``dvc repro`` sees them as up to date."""
    for start in range(0, len(addresses), batch):
        run_command(["dvc", "commit", "-f", *addresses[start : start + batch]], repo)
