"""Repair what a killed run leaves behind, so that the next run goes through.

``dvc repro``, its stage commands and the ingestion flow can be killed anywhere (``kill -9``, the
OOM killer, a power cut). Most of what they write is atomic (temp then rename), and DVC releases
its own OS locks with the dying process. A few files are not, and any of them blocks every later
run until a person repairs it. :func:`recover` repairs exactly those, one log line each:

- **Leftover temporary outputs** (``data/**/.<name>.<random>.tmp``, ``.<name>.old``): a stage
  killed before its rename leaves one beside the real outputs. DVC does not own it, so it would
  change the hashes of the folders that aggregates read (``shards`` scans ``data/prepared``). They
  are removed.
- **A torn ``.dvc/tmp/rwlock``.** DVC rewrites it in place (truncate, then one write at close); a
  kill in between leaves it empty or cut, and every DVC command then fails with
  ``RWLockFileCorruptedError``. A file that is empty, not JSON or not in DVC's own schema is removed
  (DVC reads a missing file as "no locks"), while holding DVC's own ``rwlock.lock`` guard. Entries
  of dead processes in a readable file are DVC's business: it drops them itself.
- **A ``dvc.lock`` that does not parse** (DVC rewrites it in place after every stage): restored
  from git's ``HEAD`` (the last versioned dataset state), or removed when git does not track it.
  ``dvc repro`` then reruns what the restored lock does not cover.
- **A stale git lock** (``index.lock``, ``HEAD.lock``, the branch's ref lock) left by a killed
  ``git add``/``git commit``. Only a lock that the ingestion flow's own *committing marker* shows
  to be its own is removed: the marker is written before the flow runs git and removed after git
  returns, so a marker that outlives its writer means the flow was killed inside git. A lock
  without the marker may belong to a person's git: :class:`RecoveryRefusedError`, never a blind
  delete.

Everything runs while holding DVC's repository lock (``.dvc/tmp/lock``), so no DVC process of this
repository can be running meanwhile; when another holds it, :class:`RecoveryRefusedError`.
"""

from __future__ import annotations

import contextlib
import json
import os
import re
import shutil
import socket
import subprocess
import time
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from motiontrans.errors import MotionTransError
from motiontrans.io import write_bytes_atomic

ATOMIC_LEFTOVER = re.compile(r"^\..+\.(tmp|old)$")  # motiontrans.io temp / swap names
COMMITTING_MARKER = "committing.json"  # inside the ingestion state folder (StoreLayout.state)
# A lock older than its marker cannot be the one the marked git made (a little slack for clocks
# of network filesystems).
_MARKER_SLACK_S = 2.0


class RecoveryRefusedError(MotionTransError):
    """Something is in the way that recovery must not remove on its own (a lock not its own)."""


class RepoBusyError(RecoveryRefusedError):
    """A DVC process of the repository is running: nothing to repair while it runs."""


# ----------------------------------------------------------------------------------------------
# The committing marker (written by the ingestion flow around its git commands)


@dataclass(frozen=True)
class CommittingMarker:
    """Who was running git when the marker was written."""

    pid: int
    host: str
    started: float  # time.time() when written

    def to_json(self) -> bytes:
        return (json.dumps({"pid": self.pid, "host": self.host, "started": self.started}) + "\n").encode()

    @classmethod
    def read(cls, path: Path) -> CommittingMarker | None:
        """The marker at ``path``; None when there is none. A torn marker (killed while writing it,
        which the atomic write makes unlikely) still says the flow was committing: pid 0."""
        try:
            text = path.read_text()
        except FileNotFoundError:
            return None
        try:
            doc = json.loads(text)
            return cls(int(doc["pid"]), str(doc["host"]), float(doc["started"]))
        except (ValueError, KeyError, TypeError):
            return cls(0, "", path.stat().st_mtime)


@contextlib.contextmanager
def committing(state: Path) -> Iterator[Path]:
    """Mark the block as "the flow is running git"; the marker goes when the block ends.

    The marker stays only when the process dies inside the block (a ``kill -9``): an exception
    still removes it, because git itself removes its locks when it exits, even on failure.
    """
    path = state / COMMITTING_MARKER
    marker = CommittingMarker(os.getpid(), socket.gethostname(), time.time())
    write_bytes_atomic(path, marker.to_json())
    try:
        yield path
    finally:
        path.unlink(missing_ok=True)


def _writer_alive(marker: CommittingMarker) -> bool:
    """Whether the process that wrote ``marker`` still runs (a reused pid started later is not it)."""
    import psutil

    if marker.pid <= 0 or marker.host != socket.gethostname():
        return False
    try:
        started = psutil.Process(marker.pid).create_time()
    except psutil.NoSuchProcess:
        return False
    return started <= marker.started + _MARKER_SLACK_S


# ----------------------------------------------------------------------------------------------
# The repairs


def recover(repo: Path | str, *, state: Path | str | None = None) -> list[str]:
    """Repair what a killed ``dvc repro`` or ingestion left in ``repo``; one line per repair.

    ``state`` is the ingestion flow's state folder (where its committing marker lives); default
    the one :class:`~motiontrans.store.StoreLayout` uses for ``repo``. Returns ``[]`` when nothing
    needed repair. Raises :class:`RecoveryRefusedError` when a DVC process of this repo is running
    or a git lock is not the flow's own.
    """
    root = Path(repo).resolve()
    state_dir = Path(state) if state is not None else _default_state(root)
    actions: list[str] = []
    dvc_tmp = root / ".dvc" / "tmp"
    with _dvc_repo_lock(root, dvc_tmp):
        actions += remove_leftover_temporaries(root)
        actions += repair_rwlock(root)
        actions += repair_dvc_lock(root)
        actions += repair_dvc_files(root)
    actions += repair_git_locks(root, state_dir)
    return actions


def _default_state(root: Path) -> Path:
    from motiontrans.store import StoreLayout

    return StoreLayout.for_repo(root).state


def _hardlink_lock(root: Path) -> bool:
    """DVC's ``core.hardlink_lock`` setting: which kind of lock its guards are (must match)."""
    from dvc.config import Config

    return bool(Config(dvc_dir=str(root / ".dvc"))["core"].get("hardlink_lock", False))


@contextlib.contextmanager
def _dvc_repo_lock(root: Path, dvc_tmp: Path) -> Iterator[None]:
    """Hold DVC's own repository lock (what ``dvc repro`` holds for its whole run)."""
    if not (root / ".dvc").is_dir():
        yield
        return
    from dvc.lock import LockError, make_lock

    dvc_tmp.mkdir(parents=True, exist_ok=True)
    lock = make_lock(str(dvc_tmp / "lock"), tmp_dir=str(dvc_tmp), hardlink_lock=_hardlink_lock(root))
    try:
        lock.lock()
    except LockError as exc:
        raise RepoBusyError(
            f"{root}: a DVC process holds {dvc_tmp / 'lock'}; recover only when no dvc command runs ({exc})"
        ) from None
    try:
        yield
    finally:
        lock.unlock()


def remove_leftover_temporaries(root: Path) -> list[str]:
    """Remove the hidden temporaries of atomic writes under ``data/`` (killed before the rename)."""
    actions: list[str] = []
    data = root / "data"
    if not data.is_dir():
        return actions
    for path in sorted(p for p in data.rglob(".*") if ATOMIC_LEFTOVER.match(p.name)):
        if not (path.exists() or path.is_symlink()):
            continue  # inside a leftover removed just before
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path)
        else:
            path.unlink()
        actions.append(f"removed leftover temporary {path.relative_to(root)}")
    return actions


def rwlock_problem(path: Path) -> str | None:
    """Why DVC would refuse its rwlock file at ``path`` (None: it reads it, or there is none)."""
    from dvc.rwlock import SCHEMA
    from voluptuous import Invalid

    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        return None
    except UnicodeDecodeError:
        return "not UTF-8 text"
    if not text.strip():
        return "empty"
    try:
        document = json.loads(text)
    except ValueError:
        return "not JSON"
    try:
        SCHEMA(document)
    except Invalid as exc:
        return f"not DVC's rwlock schema ({exc})"
    return None


def repair_rwlock(root: Path) -> list[str]:
    """Remove ``.dvc/tmp/rwlock`` when DVC cannot read it, under DVC's ``rwlock.lock`` guard."""
    dvc_tmp = root / ".dvc" / "tmp"
    path = dvc_tmp / "rwlock"
    if not path.exists():
        return []
    from dvc.lock import make_lock
    from dvc.rwlock import RWLOCK_LOCK

    guard = make_lock(str(dvc_tmp / RWLOCK_LOCK), tmp_dir=str(dvc_tmp), hardlink_lock=_hardlink_lock(root))
    with guard:
        problem = rwlock_problem(path)
        if problem is None:
            return []
        path.unlink()
    return [f"removed .dvc/tmp/rwlock ({problem}; torn by a killed DVC process)"]


def dvc_lock_parses(path: Path) -> bool:
    try:
        return dvc_lock_parses_text(path.read_text())
    except UnicodeDecodeError:
        return False


def repair_dvc_lock(root: Path) -> list[str]:
    """Restore every ``dvc.lock`` that does not parse (the root's, the session buckets' under
    ``pipelines/``, any other pipeline's) from git's HEAD, or remove it if git has none."""
    actions = []
    locks = [root / "dvc.lock"]
    listed = _git(root, "ls-files", "--cached", "--others", "--exclude-standard", "-z", "--", "*/dvc.yaml")
    if listed.returncode == 0:  # every pipeline file git knows (the data/ tree is never walked)
        locks += sorted({(root / name).parent / "dvc.lock" for name in listed.stdout.split("\0") if name})
    for lock in locks:
        if not lock.exists() or dvc_lock_parses(lock):
            continue
        rel = lock.relative_to(root).as_posix()
        committed = _git(root, "show", f"HEAD:{rel}")
        if committed.returncode == 0 and dvc_lock_parses_text(committed.stdout):
            write_bytes_atomic(lock, committed.stdout.encode())
            actions.append(f"{rel} did not parse (cut by a killed DVC process): restored the committed one")
            continue
        lock.unlink()
        actions.append(f"{rel} did not parse and git has no usable copy: removed it (dvc repro rebuilds it)")
    return actions


def repair_dvc_files(root: Path) -> list[str]:
    """Restore ``*.dvc`` pointer files that do not parse (``dvc add`` rewrites them in place, e.g.
    the ingested store's ``data/raw/sessions.dvc``) from git's HEAD, or remove an untracked one
    (its data is untouched; the next ``dvc add`` writes it again)."""
    listed = _git(root, "ls-files", "--cached", "--others", "--exclude-standard", "-z", "--", "*.dvc")
    if listed.returncode != 0:
        return []
    actions = []
    for rel in sorted({name for name in listed.stdout.split("\0") if name}):
        path = root / rel
        if not path.is_file() or _dvc_file_parses(path.read_bytes()):
            continue
        committed = subprocess.run(["git", "show", f"HEAD:{rel}"], cwd=root, capture_output=True, check=False)
        if committed.returncode == 0 and _dvc_file_parses(committed.stdout):
            write_bytes_atomic(path, committed.stdout)
            actions.append(f"{rel} did not parse (cut by a killed DVC process): restored the committed one")
        else:
            path.unlink()
            actions.append(
                f"{rel} did not parse and git has no usable copy: removed it (dvc add rewrites it)"
            )
    return actions


def _dvc_file_parses(data: bytes) -> bool:
    """Whether DVC would load this ``.dvc`` file (YAML, and DVC's own single-stage schema)."""
    from dvc.schema import COMPILED_SINGLE_STAGE_SCHEMA

    return _matches(data, COMPILED_SINGLE_STAGE_SCHEMA)


def dvc_lock_parses_text(text: str) -> bool:
    """Whether DVC would load this ``dvc.lock`` (YAML, and DVC's own lock-file schema)."""
    from dvc.schema import COMPILED_LOCKFILE_SCHEMA

    return _matches(text.encode("utf-8"), COMPILED_LOCKFILE_SCHEMA)


def _matches(data: bytes, schema: Any) -> bool:
    from voluptuous import Invalid

    try:
        document = yaml.safe_load(data.decode("utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError):
        return False
    if not isinstance(document, dict) or not document:
        return False
    try:
        schema(document)
    except Invalid:
        return False
    return True


def git_lock_paths(root: Path) -> list[Path]:
    """The locks a killed ``git add``/``git commit`` can leave: the index, HEAD, the branch ref."""
    names = ["index.lock", "HEAD.lock"]
    branch = _git(root, "symbolic-ref", "-q", "HEAD")
    if branch.returncode == 0 and branch.stdout.strip():
        names.append(branch.stdout.strip() + ".lock")
    paths = []
    for name in names:
        done = _git(root, "rev-parse", "--git-path", name)
        if done.returncode == 0:
            where = Path(done.stdout.strip())
            paths.append(where if where.is_absolute() else root / where)
    return paths


def repair_git_locks(root: Path, state: Path) -> list[str]:
    """Remove git locks that the flow's committing marker shows to be its own; refuse others."""
    marker_path = state / COMMITTING_MARKER
    marker = CommittingMarker.read(marker_path)
    if _git(root, "rev-parse", "--git-dir").returncode != 0:
        return []
    locks = [p for p in git_lock_paths(root) if p.exists()]
    actions: list[str] = []
    if marker is not None and _writer_alive(marker):
        raise RecoveryRefusedError(
            f"{marker_path}: the ingestion that wrote it (pid {marker.pid}) is still running git"
        )
    for lock in locks:  # every lock checked before any is removed
        if marker is None or lock.stat().st_mtime < marker.started - _MARKER_SLACK_S:
            rel = os.path.relpath(lock, root)
            raise RecoveryRefusedError(
                f"{rel} exists and is not the ingestion's own (no committing marker of a killed run"
                f" matches it): another git process may be running; if none is, remove {rel} by hand"
            )
    if marker is None:
        return actions
    for lock in locks:
        lock.unlink()
        actions.append(
            f"removed {os.path.relpath(lock, root)} left by a killed ingestion commit (pid {marker.pid})"
        )
    marker_path.unlink(missing_ok=True)
    if not actions:
        actions.append(f"cleared the committing marker of a killed ingestion (pid {marker.pid})")
    return actions


def _git(root: Path, *args: str) -> subprocess.CompletedProcess[str]:
    return subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, check=False)
