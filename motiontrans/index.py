"""The session index: which raw sessions the DAG processes, and how they relate.

``sessions.yaml`` (repository root) is the session list of the DAG. It is written by
``motiontrans index`` (and by the ingestion flow), sorted and canonical, so the same raw store and
the same previous index always give the same bytes::

    calibration:            # calibration sessions
      <id>: {file: data/raw/<id>.mcap, bucket: b0000}
    human:                  # human demonstrations, each with its calibration session
      <id>: {file: data/raw/<id>.mcap, calibration: <calibration id>, bucket: b0000}
    robot:                  # robot teleoperation sessions
      <id>: {file: data/raw/<id>.mcap, bucket: b0000}
    episodes:               # human + robot, for the stages common to both
      <id>: {file: ..., kind: human|robot, bucket: b0000}

Every session belongs to a bucket (:mod:`motiontrans.pipelines`): the index writes each bucket's
manifest and pipeline file under ``pipelines/sessions/<bucket>/``, and those run the per-session
stages, many sessions to a process. A session keeps its bucket across rewrites of the index
(read back from the previous ``sessions.yaml``); new sessions fill new buckets.
"""

from __future__ import annotations

import os
import struct
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml
from mcap.exceptions import McapError
from mcap.reader import make_reader

from motiontrans.buckets import DEFAULT_BUCKET_SIZE, assign_buckets
from motiontrans.errors import SessionError
from motiontrans.io import write_bytes_atomic
from motiontrans.pipelines import write_pipelines
from motiontrans.recording import schema as S

INDEX_FORMAT_VERSION = 2


@dataclass(frozen=True)
class IndexedSession:
    session_id: str
    kind: str
    file: str  # path as written into the index (relative to the index's base directory)
    calibration: str = ""


def read_session_metadata(path: Path) -> dict[str, str]:
    """The ``session`` metadata record of one MCAP file, read without touching its messages."""
    try:
        with open(path, "rb") as handle:
            for record in make_reader(handle).iter_metadata():
                if record.name == S.METADATA_SESSION:
                    return dict(record.metadata)
    except (McapError, OSError, ValueError, EOFError, struct.error) as exc:
        raise SessionError(path, f"cannot read metadata: {exc}", code="unreadable") from exc
    raise SessionError(path, "no 'session' metadata record", code="missing_metadata")


def scan_raw_store(raw_dir: Path, base: Path) -> list[IndexedSession]:
    """Every ``*.mcap`` under ``raw_dir``, with paths relative to ``base``; sorted by session id."""
    sessions: dict[str, IndexedSession] = {}
    for path in sorted(Path(raw_dir).rglob("*.mcap")):
        meta = read_session_metadata(path)
        session_id, kind = meta.get("session_id", ""), meta.get("session_kind", "")
        if kind not in S.SESSION_KINDS or not session_id:
            raise SessionError(
                path, f"bad session metadata (kind {kind!r}, id {session_id!r})", code="bad_metadata"
            )
        if session_id in sessions:
            raise SessionError(
                path,
                f"session id also used by {sessions[session_id].file}",
                code="duplicate_session",
                session_id=session_id,
            )
        rel = os.path.relpath(path, base)
        sessions[session_id] = IndexedSession(session_id, kind, rel, meta.get("calibration_session_id", ""))
    return [sessions[k] for k in sorted(sessions)]


def build_index(sessions: list[IndexedSession], buckets: dict[str, str] | None = None) -> dict[str, Any]:
    """The index document; a human session whose calibration session is absent is an error.
    ``buckets``: {session id: bucket} (default: :func:`motiontrans.pipelines.assign_buckets` from
    scratch)."""
    if buckets is None:
        buckets = assign_buckets([s.session_id for s in sessions], {})
    calibration_ids = {s.session_id for s in sessions if s.kind == "calibration"}
    index: dict[str, Any] = {"calibration": {}, "human": {}, "robot": {}, "episodes": {}}
    for s in sessions:
        bucket = buckets[s.session_id]
        if s.kind == "calibration":
            index["calibration"][s.session_id] = {"file": s.file, "bucket": bucket}
            continue
        if s.kind == "human":
            if s.calibration not in calibration_ids:
                raise SessionError(
                    s.file,
                    f"calibration session {s.calibration!r} is not in the raw store",
                    code="missing_calibration",
                    session_id=s.session_id,
                )
            index["human"][s.session_id] = {"file": s.file, "calibration": s.calibration, "bucket": bucket}
        else:
            index["robot"][s.session_id] = {"file": s.file, "bucket": bucket}
        index["episodes"][s.session_id] = {"file": s.file, "kind": s.kind, "bucket": bucket}
    return index


def dump_index(index: dict[str, Any]) -> bytes:
    header = f"# Session index (format {INDEX_FORMAT_VERSION}); `motiontrans index` writes it\n"
    return (header + yaml.safe_dump(index, sort_keys=True, default_flow_style=False)).encode()


def previous_buckets(index_path: Path) -> dict[str, str]:
    """{session id: bucket} of an existing index (none when it is absent or of format 1)."""
    if not Path(index_path).is_file():
        return {}
    document = load_index(index_path)
    return {
        sid: str(entry["bucket"])
        for section in ("calibration", "episodes")
        for sid, entry in document[section].items()
        if isinstance(entry, dict) and "bucket" in entry
    }


def write_index(
    raw_dir: Path,
    index_path: Path,
    *,
    bucket_size: int = DEFAULT_BUCKET_SIZE,
    repack: bool = False,
    pipelines: bool | None = None,
) -> dict[str, Any]:
    """Scan ``raw_dir`` and write the index atomically (paths relative to the index's folder, the
    repository root), keeping each known session's bucket unless ``repack``; with ``pipelines``,
    also (re)write the bucket pipelines under that folder. ``None``: unless the folder's
    ``dvc.yaml`` expands the index itself (``vars`` + ``foreach``, as small test DAGs do)."""
    index_path = Path(index_path)
    sessions = scan_raw_store(raw_dir, index_path.resolve().parent)
    previous = {} if repack else previous_buckets(index_path)
    index = build_index(sessions, assign_buckets([s.session_id for s in sessions], previous, bucket_size))
    write_bytes_atomic(index_path, dump_index(index))
    if pipelines is None:
        pipelines = not expands_index_itself(index_path)
    if pipelines:
        write_pipelines(index, index_path.resolve().parent)
    return index


def expands_index_itself(index_path: Path) -> bool:
    """Whether the ``dvc.yaml`` beside the index loads it as ``vars`` (per-session ``foreach``
    stages of its own, so no bucket pipelines)."""
    dvc_yaml = Path(index_path).resolve().parent / "dvc.yaml"
    if not dvc_yaml.is_file():
        return False
    document = yaml.safe_load(dvc_yaml.read_text()) or {}
    return Path(index_path).name in [str(v) for v in document.get("vars", []) if isinstance(v, str)]


def load_index(index_path: Path) -> dict[str, Any]:
    document = yaml.safe_load(Path(index_path).read_text()) or {}
    return {key: document.get(key) or {} for key in ("calibration", "human", "robot", "episodes")}
