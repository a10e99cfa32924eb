"""The session index: which raw sessions the DAG processes, and how they relate.

``sessions.yaml`` (repository root) is the one place the session list reaches ``dvc.yaml``: it is
loaded through ``vars`` and expanded with ``foreach``, so every session gets its own stages
(``ingest@<id>``, ``retarget_human@<id>``, ...) and adding one session adds stages without touching
the others. It is written by ``motiontrans index`` (and by the ingestion flow), sorted and
canonical, so the same raw store always gives the same bytes::

    calibration:            # calibration sessions
      <id>: {file: data/raw/<id>.mcap}
    human:                  # human demonstrations, each with its calibration session
      <id>: {file: data/raw/<id>.mcap, calibration: <calibration id>}
    robot:                  # robot teleoperation sessions
      <id>: {file: data/raw/<id>.mcap}
    episodes:               # human + robot, for the stages common to both
      <id>: {file: ..., kind: human|robot}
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

from motiontrans.errors import SessionError
from motiontrans.io import write_bytes_atomic
from motiontrans.recording import schema as S

INDEX_FORMAT_VERSION = 1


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


def build_index(sessions: list[IndexedSession]) -> dict[str, Any]:
    """The index document; a human session whose calibration session is absent is an error."""
    calibration_ids = {s.session_id for s in sessions if s.kind == "calibration"}
    index: dict[str, Any] = {"calibration": {}, "human": {}, "robot": {}, "episodes": {}}
    for s in sessions:
        if s.kind == "calibration":
            index["calibration"][s.session_id] = {"file": s.file}
            continue
        if s.kind == "human":
            if s.calibration not in calibration_ids:
                raise SessionError(
                    s.file,
                    f"calibration session {s.calibration!r} is not in the raw store",
                    code="missing_calibration",
                    session_id=s.session_id,
                )
            index["human"][s.session_id] = {"file": s.file, "calibration": s.calibration}
        else:
            index["robot"][s.session_id] = {"file": s.file}
        index["episodes"][s.session_id] = {"file": s.file, "kind": s.kind}
    return index


def dump_index(index: dict[str, Any]) -> bytes:
    header = f"# Session index (format {INDEX_FORMAT_VERSION}); `motiontrans index` writes it\n"
    return (header + yaml.safe_dump(index, sort_keys=True, default_flow_style=False)).encode()


def write_index(raw_dir: Path, index_path: Path) -> dict[str, Any]:
    """Scan ``raw_dir`` and write the index atomically; paths are relative to the index's folder."""
    index = build_index(scan_raw_store(raw_dir, Path(index_path).resolve().parent))
    write_bytes_atomic(index_path, dump_index(index))
    return index


def load_index(index_path: Path) -> dict[str, Any]:
    document = yaml.safe_load(Path(index_path).read_text()) or {}
    return {key: document.get(key) or {} for key in ("calibration", "human", "robot", "episodes")}
