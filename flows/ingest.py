"""The ingestion flow: inbox -> validated raw store (or quarantine) -> index -> rebuild -> version.

Composes :mod:`motiontrans.store` (moves, quarantine, lock, git/dvc) with the validator and the
index writer; no transform logic lives here. One run, under the ingestion lock:

1. repair what a killed run left behind (:func:`motiontrans.recovery.recover`: torn DVC rwlock,
   a ``dvc.lock`` that does not parse, git locks of its own killed commit, temporaries), one log
   line per repair;
2. list ``*.mcap`` in the inbox (a folder or any fsspec URL; what is passed over is logged with
   why), copy each into the store folder (task with retries), validate the copy;
3. admit, calibration sessions first: good -> ``data/raw/sessions/<id>.mcap`` (never overwritten),
   bad -> quarantine with ``<name>.reason.json``; human sessions whose calibration has not arrived
   stay in the inbox; only then is the inbox copy deleted (task with retries);
4. rewrite ``sessions.yaml`` (and the session buckets' pipelines: the new sessions get a bucket
   of their own), ``dvc add`` the ingested store (DVC repos), run the rebuild (``dvc repro`` by
   default; task with retries), commit ``sessions.yaml`` + ``dvc.lock`` + ``pipelines/sessions/``
   (+ the store's ``.dvc`` pointer) when they changed, and ``dvc push`` when a default remote is set.

Step 4 runs whenever step 3 may have changed the store (a "pending" marker is written before the
first admission and cleared after step 4), so a run killed anywhere is finished by the next one.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from prefect import flow, get_run_logger, task
from prefect.cache_policies import NO_CACHE

from motiontrans import store as st
from motiontrans import vcs
from motiontrans.buckets import PIPELINES_DIR
from motiontrans.recovery import RepoBusyError

if TYPE_CHECKING:
    from motiontrans.recording.validate import ValidationResult

DEFAULT_AUTHOR = "motiontrans ingest <ingest@motiontrans.invalid>"
DEFAULT_REBUILD = "dvc repro"
FLOW_NAME = "motiontrans-ingest"

# Every task has side effects on disk: each is declared with cache_policy=NO_CACHE (Prefect's
# default cache key includes the inputs, so a rerun would otherwise skip the work).


@dataclass(frozen=True)
class IngestFlowConfig:
    """One ingestion run's settings: the flow's parameters, and the options of ``ingest-inbox`` and
    ``serve-ingest`` (``commands/ingest_inbox.py`` builds both commands' options from these fields).

    Paths other than ``inbox`` are relative to ``repo``; ``None`` means the layout's default
    (store ``data/raw/sessions``, quarantine ``data/quarantine``, index ``sessions.yaml``).
    """

    inbox: str  # a folder or any fsspec URL
    repo: str = "."
    store: str | None = None
    quarantine: str | None = None
    index: str | None = None
    rebuild_command: str = DEFAULT_REBUILD  # "" skips the rebuild
    rebuild_timeout_s: float | None = None
    min_age_s: float = 10.0  # inbox files younger than this may still be uploading
    commit: bool = True
    author: str = DEFAULT_AUTHOR
    push: bool = True
    track_raw: bool = True  # ``dvc add`` the ingested raw store
    lock_timeout_s: float = 30.0
    retry_delay_s: float = 10.0

    def layout(self) -> st.StoreLayout:
        return st.StoreLayout.for_repo(
            self.repo, store=self.store, quarantine=self.quarantine, index=self.index
        )

    def resolved(self) -> IngestFlowConfig:
        """Local paths made absolute (a served run may start in another working directory)."""

        def absolute(path: str | None) -> str | None:
            return None if path is None else str(Path(path).resolve())

        inbox = self.inbox if "://" in self.inbox else str(Path(self.inbox).resolve())
        return dataclasses.replace(
            self,
            inbox=inbox,
            repo=str(Path(self.repo).resolve()),
            store=absolute(self.store),
            quarantine=absolute(self.quarantine),
            index=absolute(self.index),
        )

    def flow_parameters(self) -> dict[str, Any]:
        """The keyword parameters of :func:`ingest_inbox` (what a Prefect deployment stores)."""
        return dataclasses.asdict(self)


@task(name="recover", cache_policy=NO_CACHE)
def recover_repo(layout: st.StoreLayout) -> list[str]:
    """Repair what a killed run (of this flow or of ``dvc repro``) left; one line per repair."""
    from motiontrans.recovery import recover

    return recover(layout.repo, state=layout.state)


@task(name="scan-inbox", cache_policy=NO_CACHE)
def scan_inbox(inbox: str, min_age_s: float) -> st.InboxScan:
    fs, root = st.open_inbox(inbox)
    return st.list_inbox(fs, root, min_age_s=min_age_s)


@task(name="fetch", retries=3, retry_delay_seconds=10, cache_policy=NO_CACHE)
def fetch(inbox: str, entry: st.InboxEntry, store_dir: Path) -> tuple[Path, str]:
    """Copy one inbox file into a temp file in the store (transient I/O errors are retried)."""
    fs, _ = st.open_inbox(inbox)
    return st.fetch_entry(fs, entry, store_dir)


@task(name="validate", cache_policy=NO_CACHE)
def validate(path: Path) -> ValidationResult:
    from motiontrans.recording import validate_file

    return validate_file(path)


@task(name="admit", cache_policy=NO_CACHE)
def admit(
    tmp: Path,
    sha256: str,
    result: ValidationResult,
    entry: st.InboxEntry,
    layout: st.StoreLayout,
    known: dict,
) -> st.Admission:
    return st.admit(tmp, sha256, result, name=entry.name, source=entry.url, layout=layout, known=known)


@task(name="remove-from-inbox", retries=3, retry_delay_seconds=10, cache_policy=NO_CACHE)
def remove_from_inbox(inbox: str, entry: st.InboxEntry) -> None:
    fs, _ = st.open_inbox(inbox)
    st.remove_entry(fs, entry)


@task(name="update-index", cache_policy=NO_CACHE)
def update_index(layout: st.StoreLayout) -> dict[str, Any]:
    """Rewrite the session index from the raw root; whether it changed and which ids it gained."""
    from motiontrans.index import load_index, write_index

    def ids(doc: dict[str, Any]) -> set[str]:
        return set(doc["calibration"]) | set(doc["episodes"])

    old = layout.index.read_bytes() if layout.index.exists() else b""
    before = ids(load_index(layout.index)) if old else set()
    after = ids(write_index(layout.raw_root, layout.index))
    return {
        "changed": layout.index.read_bytes() != old,
        "added": sorted(after - before),
        "sessions": len(after),
    }


@task(name="track-raw-store", cache_policy=NO_CACHE)
def track_raw_store(layout: st.StoreLayout) -> list[str]:
    return vcs.dvc_track(layout.repo, layout.store)


@task(name="rebuild", retries=2, retry_delay_seconds=30, cache_policy=NO_CACHE)
def rebuild(repo: Path, command: str, timeout_s: float | None) -> str:
    """The dataset rebuild (``dvc repro``) in the repository root; its output's last lines."""
    done = vcs.run_command(command, repo, timeout_s=timeout_s)
    return "\n".join((done.stdout + done.stderr).strip().splitlines()[-20:])


@task(name="commit-version", cache_policy=NO_CACHE)
def commit_version(layout: st.StoreLayout, paths: list[str], message: str, author: str) -> str | None:
    return vcs.git_commit_paths(layout.repo, paths, message, author, state=layout.state)


@task(name="push-artifacts", retries=3, retry_delay_seconds=10, cache_policy=NO_CACHE)
def push_artifacts(repo: Path, remote: str) -> None:
    vcs.dvc_push(repo, remote)


@flow(name=FLOW_NAME)
def ingest_inbox(
    inbox: str,
    repo: str = ".",
    store: str | None = None,
    quarantine: str | None = None,
    index: str | None = None,
    rebuild_command: str = DEFAULT_REBUILD,
    rebuild_timeout_s: float | None = None,
    min_age_s: float = 10.0,
    commit: bool = True,
    author: str = DEFAULT_AUTHOR,
    push: bool = True,
    track_raw: bool = True,
    lock_timeout_s: float = 30.0,
    retry_delay_s: float = 10.0,
) -> dict[str, Any]:
    """Ingest every recording in ``inbox`` into the repository ``repo``; a summary dict.

    The parameters are the fields of :class:`IngestFlowConfig` (kept as separate parameters so
    Prefect shows and schedules each; ``ingest_inbox(**config.flow_parameters())``). Returns
    ``{"skipped": reason}`` when another ingestion holds the lock or a DVC command runs in the
    repo. Raises :class:`~motiontrans.recovery.RecoveryRefusedError` when a
    git lock that is not its own blocks the repository, and
    :class:`~motiontrans.store.StoreError` at the end (after finishing everything else) when a
    recording conflicted with a stored session, so the run shows as failed.
    """
    config = IngestFlowConfig(
        inbox,
        repo,
        store,
        quarantine,
        index,
        rebuild_command,
        rebuild_timeout_s,
        min_age_s,
        commit,
        author,
        push,
        track_raw,
        lock_timeout_s,
        retry_delay_s,
    )
    logger = get_run_logger()
    layout = config.layout()
    try:
        with st.ingest_lock(layout, config.lock_timeout_s):
            summary = _ingest_locked(config, layout)
    except (st.StoreBusyError, RepoBusyError) as exc:
        logger.warning("skipped: %s", exc)
        return {"skipped": str(exc)}
    if summary["conflict"]:
        names = ", ".join(f"{a['name']} ({a['reason']})" for a in summary["conflict"])
        raise st.StoreError(f"{len(summary['conflict'])} recording(s) conflict with the store: {names}")
    return summary


def _ingest_locked(config: IngestFlowConfig, layout: st.StoreLayout) -> dict[str, Any]:
    logger = get_run_logger()
    recovered = recover_repo(layout)
    for line in recovered:
        logger.warning("recovered: %s", line)
    for folder in (layout.store, layout.quarantine):
        for path in st.clean_temporaries(folder):
            logger.info("removed a temporary left by an interrupted run: %s", st.shown(str(path)))
    layout.store.mkdir(parents=True, exist_ok=True)
    summary: dict[str, Any] = {
        o: [] for o in (st.ADDED, st.PRESENT, st.QUARANTINED, st.CONFLICT, st.DEFERRED)
    }
    summary.update(
        recovered=recovered, failed=[], passed_over=[], index=None, rebuilt=False, commit=None, pushed=None
    )

    inbox, retry_delay_s = config.inbox, config.retry_delay_s
    scan = scan_inbox(inbox, config.min_age_s)
    logger.info("inbox %s: %d recording(s)", st.shown(inbox), len(scan.entries))
    for url, reason in scan.passed_over:
        summary["passed_over"].append({"source": url, "reason": reason})
        logger.warning("passed over %s: %s; it stays in the inbox", st.shown(url), reason)
    fetch_retrying = fetch.with_options(retry_delay_seconds=retry_delay_s)
    fetched = []
    for entry in scan.entries:
        state = fetch_retrying(inbox, entry, layout.store, return_state=True)
        if state.is_failed():
            _failed(summary, entry, f"could not copy it: {state.message}")
            continue
        tmp, sha = state.result()
        fetched.append((entry, tmp, sha, validate(tmp)))
    was_pending = st.is_pending(layout)  # a previous run stopped before publishing
    if fetched:
        st.mark_pending(layout)  # from here on the store may be ahead of index/dataset/commit
    known = st.known_sessions(layout)
    remove_retrying = remove_from_inbox.with_options(retry_delay_seconds=retry_delay_s)
    for entry, tmp, sha, result in sorted(fetched, key=lambda f: st.admission_order(f[3].kind, f[0].name)):
        admitted = admit(tmp, sha, result, entry, layout, known, return_state=True)
        if admitted.is_failed():  # this file's problem only: it stays in the inbox, the batch goes on
            tmp.unlink(missing_ok=True)
            _failed(summary, entry, f"could not be admitted: {admitted.message}")
            continue
        admission = admitted.result()
        known = st.remember(known, admission)
        summary[admission.outcome].append(admission.to_dict())
        log = (
            logger.warning if admission.outcome in (st.QUARANTINED, st.CONFLICT, st.DEFERRED) else logger.info
        )
        log(
            "%s: %s %s %s",
            st.shown(entry.name),
            admission.outcome,
            st.shown(admission.path),
            admission.reason,
        )
        if admission.done:
            removed = remove_retrying(inbox, entry, return_state=True)
            if removed.is_failed():  # stays in the inbox; the next run finds it stored: a no-op
                _failed(summary, entry, f"could not delete it from the inbox: {removed.message}")

    if not was_pending and all(a["outcome"] == st.DEFERRED for a in _admissions(summary)):
        st.clear_pending(layout)  # only deferrals: nothing to publish
    if st.is_pending(layout):
        _publish(config, layout, summary)
        st.clear_pending(layout)
    return summary


def _failed(summary: dict[str, Any], entry: st.InboxEntry, reason: str) -> None:
    summary["failed"].append({"name": entry.name, "source": entry.url, "reason": reason})
    get_run_logger().error("%s: %s; it stays in the inbox", st.shown(entry.url), st.shown(reason))


def _admissions(summary: dict[str, Any]) -> list[dict[str, str]]:
    return [a for o in (st.ADDED, st.PRESENT, st.QUARANTINED, st.CONFLICT, st.DEFERRED) for a in summary[o]]


def _publish(config: IngestFlowConfig, layout: st.StoreLayout, summary: dict[str, Any]) -> None:
    """Index, rebuild, commit, push: idempotent, so a rerun after a crash simply repeats it."""
    logger = get_run_logger()
    summary["index"] = update_index(layout)
    dvc_repo = vcs.is_dvc_repo(layout.repo)
    paths = [layout.rel(layout.index), "dvc.lock"]
    if (layout.repo / PIPELINES_DIR).is_dir():  # the session buckets' pipelines and their locks
        paths.append(PIPELINES_DIR)
    retry_delay_s = config.retry_delay_s
    if config.track_raw and dvc_repo and any(layout.store.glob(f"*{st.SESSION_SUFFIX}")):
        paths += track_raw_store(layout)
    if config.rebuild_command.strip():
        rebuild.with_options(retry_delay_seconds=max(retry_delay_s, 0))(
            layout.repo, config.rebuild_command, config.rebuild_timeout_s
        )
        summary["rebuilt"] = True
    if config.commit and vcs.is_git_repo(layout.repo):
        added = summary["index"]["added"]
        message = f"Ingest: {summary['index']['sessions']} session(s) in {layout.rel(layout.index)}"
        if added:
            message += "\n\nAdded: " + ", ".join(added)
        summary["commit"] = commit_version(layout, paths, message, config.author)
        logger.info("versioned state: %s", summary["commit"] or "unchanged, no commit")
    if config.push and dvc_repo:
        remote = vcs.dvc_default_remote(layout.repo)
        if remote:
            push_artifacts.with_options(retry_delay_seconds=retry_delay_s)(layout.repo, remote)
            summary["pushed"] = remote


def serve(config: IngestFlowConfig, *, interval_s: float = 600.0, name: str = "scheduled-ingest") -> None:
    """Serve :func:`ingest_inbox` with ``config`` on an interval schedule against the configured
    Prefect server.

    Blocks until interrupted. The flow is registered by module path (``flows.ingest``) so the
    runner can load it from any working directory.
    """
    from prefect.types.entrypoint import EntrypointType

    ingest_inbox.serve(
        name=name,
        interval=interval_s,
        parameters=config.resolved().flow_parameters(),
        limit=1,
        entrypoint_type=EntrypointType.MODULE_PATH,
    )
