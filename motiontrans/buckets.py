"""Session buckets: which sessions one run of a per-session stage processes (the manifest format),
and where their outputs go.

``pipelines/sessions/<bucket>/bucket.yaml`` lists a bucket's sessions; the bucket's pipeline
(:mod:`motiontrans.pipelines`, which also explains why buckets exist) passes it to the stages'
``--bucket`` mode. Format (version :data:`BUCKET_FORMAT_VERSION`)::

    format: 1
    bucket: b0000
    sessions:
      <id>: {file: <raw .mcap, relative to the manifest's folder>, kind: calibration|human|robot,
             calibration: <calibration session id, human sessions only>}

Outputs: one folder per bucket and stage, one folder per session inside it
(``data/ingest/<bucket>/<id>/``, ``data/retarget/<bucket>/<id>/``, ``data/prepared/<bucket>/<id>/``)
and one file per calibration session (``data/calibration/<id>.json``). One DVC output per bucket,
not per session: DVC's cost of a directory output grows with the number of directory outputs in
the repository (quadratically: 9,600 per-session folders made a no-op ``dvc status`` take 15 s at
1,000 sessions). :func:`session_folders` finds the sessions in either layout.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import yaml

from motiontrans.errors import SessionError
from motiontrans.io import is_temporary

BUCKET_FORMAT_VERSION = 1
PIPELINES_DIR = "pipelines/sessions"
BUCKET_FILE = "bucket.yaml"
# Sessions per bucket: DVC checks every stage's code deps, params and outputs on a no-op status, so
# fewer, larger buckets keep it short (3,213 dummy sessions: 11 s at 64, 7 s at 256); a new batch of
# sessions gets buckets of its own whatever their size.
DEFAULT_BUCKET_SIZE = 256

# Where the per-session stages write, relative to the repository root.
CALIBRATION_ROOT = "data/calibration"
INGEST_ROOT = "data/ingest"
RETARGET_ROOT = "data/retarget"
PREPARED_ROOT = "data/prepared"


@dataclass(frozen=True)
class BucketSession:
    """One session of a bucket; ``file`` relative to the repository root."""

    session_id: str
    kind: str  # calibration | human | robot
    file: str
    calibration: str = ""  # human sessions: the calibration session id


@dataclass(frozen=True)
class Bucket:
    name: str
    sessions: tuple[BucketSession, ...]  # sorted by session id

    def of_kind(self, *kinds: str) -> tuple[BucketSession, ...]:
        return tuple(s for s in self.sessions if s.kind in kinds)


def bucket_name(number: int) -> str:
    return f"b{number:04d}"


def _bucket_number(name: str) -> int:
    if len(name) != 5 or name[0] != "b" or not name[1:].isdigit():
        raise ValueError(f"bad bucket name {name!r} (expected b0000..b9999)")
    return int(name[1:])


def assign_buckets(
    session_ids: Iterable[str], previous: Mapping[str, str], bucket_size: int = DEFAULT_BUCKET_SIZE
) -> dict[str, str]:
    """{session id: bucket}: known sessions keep ``previous[id]``; new ones, in id order, fill new
    buckets numbered after the highest one ``previous`` knows (a number is never reused, so a
    removed bucket's old lock cannot pass for a new one's)."""
    if bucket_size < 1:
        raise ValueError(f"bucket_size must be >= 1, got {bucket_size}")
    ids = sorted(set(session_ids))
    kept = {sid: previous[sid] for sid in ids if sid in previous}
    numbers = [_bucket_number(b) for b in previous.values()]
    next_number = max(numbers) + 1 if numbers else 0
    new = [sid for sid in ids if sid not in kept]
    for start in range(0, len(new), bucket_size):
        for sid in new[start : start + bucket_size]:
            kept[sid] = bucket_name(next_number)
        next_number += 1
    return {sid: kept[sid] for sid in ids}


# ----------------------------------------------------------------------------------------------
# The bucket manifest


def _relative(path: str, start: str) -> str:
    return Path(os.path.relpath(path, start)).as_posix()


def dump_bucket(bucket: Bucket) -> bytes:
    """The manifest: paths relative to the manifest's own folder, so it reads from anywhere."""
    folder = f"{PIPELINES_DIR}/{bucket.name}"
    sessions: dict[str, dict[str, str]] = {}
    for s in bucket.sessions:
        entry = {"file": _relative(s.file, folder), "kind": s.kind}
        if s.calibration:
            entry["calibration"] = s.calibration
        sessions[s.session_id] = entry
    header = (
        f"# Bucket {bucket.name} (format {BUCKET_FORMAT_VERSION}): the sessions its stages process. "
        "Written by `motiontrans index`; do not edit.\n"
    )
    body = {"format": BUCKET_FORMAT_VERSION, "bucket": bucket.name, "sessions": sessions}
    return (header + yaml.safe_dump(body, sort_keys=True, default_flow_style=False)).encode()


def read_bucket(path: Path | str) -> tuple[Bucket, dict[str, Path]]:
    """A manifest and the raw file of each of its sessions: the manifest's folder joined with the
    entry and normalised, so a relative manifest path gives the same relative raw paths that a
    per-session command line would (they end up in rejection reasons)."""
    path = Path(path)
    try:
        document = yaml.safe_load(path.read_text())
    except (OSError, yaml.YAMLError) as exc:
        raise SessionError(path, f"unreadable bucket manifest ({exc})", code="bad_bucket") from None
    if not isinstance(document, dict) or document.get("format") != BUCKET_FORMAT_VERSION:
        raise SessionError(
            path, f"not a bucket manifest of format {BUCKET_FORMAT_VERSION}", code="bad_bucket"
        )
    sessions, files = [], {}
    for sid, entry in sorted((document.get("sessions") or {}).items()):
        if not isinstance(entry, dict) or "file" not in entry or "kind" not in entry:
            raise SessionError(path, f"session {sid!r} lacks file/kind", code="bad_bucket", session_id=sid)
        files[sid] = Path(os.path.normpath(path.parent / entry["file"]))
        sessions.append(
            BucketSession(sid, str(entry["kind"]), str(entry["file"]), str(entry.get("calibration", "")))
        )
    return Bucket(str(document.get("bucket", path.parent.name)), tuple(sessions)), files


def session_folders(root: Path | str, marker: str) -> dict[str, Path]:
    """The session folders under a stage's output root, keyed by folder name (the session id), in
    id order: ``root/<id>/`` or, in the buckets' layout, ``root/<bucket>/<id>/``. A folder counts
    when it holds ``marker``; temporaries are skipped; one id in two places is an error."""
    found: dict[str, Path] = {}
    root = Path(root)
    candidates = [*root.glob(f"*/{marker}"), *root.glob(f"*/*/{marker}")]
    for path in sorted(candidates):
        folder = path.parent
        if any(is_temporary(p) for p in (folder, folder.parent) if p != root):
            continue
        if folder.name in found:
            raise SessionError(
                folder,
                f"session also at {found[folder.name]}",
                code="duplicate_session",
                session_id=folder.name,
            )
        found[folder.name] = folder
    return dict(sorted(found.items()))
