"""Session buckets: the per-session stages as a few DVC stages over many sessions each.

One DVC stage per session stops scaling long before the paper's 3,213 sessions: DVC rewrites the
whole ``dvc.lock`` after every stage it runs (quadratic in the stage count, treeverse/dvc#10629),
checks every stage on a no-op ``dvc status``, and each stage pays a Python start-up. So the index
(:mod:`motiontrans.index`) puts sessions into **buckets**, and each bucket gets its own pipeline
file with its own lock::

    pipelines/sessions/<bucket>/bucket.yaml   # the bucket's sessions (format BUCKET_FORMAT_VERSION)
    pipelines/sessions/<bucket>/dvc.yaml      # its stages: calibrate, ingest, retarget, prepare
    pipelines/sessions/<bucket>/dvc.lock      # written by dvc repro

Each stage runs one process over the bucket's sessions and still writes one output per session
(``data/ingest/<id>``, ``data/retarget/<id>``, ``data/prepared/<id>``,
``data/calibration/<id>.json``), declared one by one, so every session stays addressable and
traceable to its raw file and params in the bucket's ``dvc.lock``. The aggregates in the root
``dvc.yaml`` depend on the output folders, and DVC collects every ``dvc.yaml`` in the repository,
so ``dvc repro`` stays the one command.

**Assignment is by arrival.** A session keeps the bucket it was first given; sessions that are new
to the index, in session-id order, fill new buckets of at most ``bucket_size``. Adding sessions
therefore never reruns an existing bucket. (A weekly batch of recordings becomes a bucket of its
own.) Removing or changing a session reruns its bucket. ``motiontrans index --repack`` forgets the
old assignment and packs every session afresh (which reruns every bucket). The dataset's content
does not depend on the assignment: every per-session output is a function of that session alone,
and the aggregates read the sessions in id order.

The files here are generated and committed; their code deps come from the stage modules' import
closure (:mod:`motiontrans.codedeps`), and a test checks that the committed files are what
:func:`render_pipelines` writes.
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml

from motiontrans.buckets import (
    BUCKET_FILE,
    CALIBRATION_ROOT,
    INGEST_ROOT,
    PIPELINES_DIR,
    PREPARED_ROOT,
    RETARGET_ROOT,
    Bucket,
    BucketSession,
    dump_bucket,
)
from motiontrans.codedeps import PROJECT_ROOT, stage_code_deps
from motiontrans.io import write_bytes_atomic

PIPELINE_FILE = "dvc.yaml"


# ----------------------------------------------------------------------------------------------
# The pipeline file


def _stage(cmd: str, deps: list[str], params: str, outs: list[str]) -> dict[str, Any]:
    # wdir: the repository root, so every path reads as in the root dvc.yaml.
    return {"wdir": "../../..", "cmd": cmd, "deps": deps, "params": [params], "outs": outs}


def pipeline_document(bucket: Bucket, root: Path = PROJECT_ROOT) -> dict[str, Any]:
    """The bucket's stages (only those it has sessions for)."""
    manifest = f"{PIPELINES_DIR}/{bucket.name}/{BUCKET_FILE}"
    stages: dict[str, Any] = {}
    calibrations = bucket.of_kind("calibration")
    episodes = bucket.of_kind("human", "robot")
    if calibrations:
        stages["calibrate"] = _stage(
            f"motiontrans calibrate --bucket {manifest} --out {CALIBRATION_ROOT} --params params.yaml",
            [manifest, *(s.file for s in calibrations), *stage_code_deps("stages.calibrate", root)],
            "calibrate",
            [f"{CALIBRATION_ROOT}/{s.session_id}.json" for s in calibrations],
        )
    if episodes:
        needed = sorted({s.calibration for s in episodes if s.kind == "human"})
        ingest, retarget, prepared = (
            f"{r}/{bucket.name}" for r in (INGEST_ROOT, RETARGET_ROOT, PREPARED_ROOT)
        )
        stages["ingest"] = _stage(
            f"motiontrans ingest --bucket {manifest} --out {ingest} --params params.yaml",
            [manifest, *(s.file for s in episodes), *stage_code_deps("stages.ingest", root)],
            "ingest",
            [ingest],
        )
        stages["retarget"] = _stage(
            f"motiontrans retarget --bucket {manifest} --ingest {ingest} "
            f"--calibration {CALIBRATION_ROOT} --out {retarget} --params params.yaml",
            [
                manifest,
                ingest,
                *(f"{CALIBRATION_ROOT}/{cal}.json" for cal in needed),
                *stage_code_deps("stages.retarget", root),
            ],
            "retarget",
            [retarget],
        )
        stages["prepare"] = _stage(
            f"motiontrans prepare --bucket {manifest} --ingest {ingest} --retarget {retarget} "
            f"--out {prepared} --params params.yaml",
            [manifest, ingest, retarget, *stage_code_deps("stages.prepare", root)],
            "prepare",
            [prepared],
        )
    return {"stages": stages}


def dump_pipeline(bucket: Bucket, root: Path = PROJECT_ROOT) -> bytes:
    header = (
        f"# Stages of session bucket {bucket.name}, generated by `motiontrans index` from sessions.yaml "
        "(motiontrans/pipelines.py); do not edit.\n"
    )
    return (header + yaml.safe_dump(pipeline_document(bucket, root), sort_keys=False, width=120)).encode()


def buckets_of(index: Mapping[str, Any]) -> list[Bucket]:
    """The buckets of an index document (every session entry carries ``bucket``)."""
    members: dict[str, list[BucketSession]] = {}
    for sid, entry in index.get("calibration", {}).items():
        members.setdefault(entry["bucket"], []).append(BucketSession(sid, "calibration", entry["file"]))
    for sid, entry in index.get("episodes", {}).items():
        calibration = index.get("human", {}).get(sid, {}).get("calibration", "")
        members.setdefault(entry["bucket"], []).append(
            BucketSession(sid, entry["kind"], entry["file"], calibration)
        )
    return [
        Bucket(name, tuple(sorted(sessions, key=lambda s: s.session_id)))
        for name, sessions in sorted(members.items())
    ]


def render_pipelines(index: Mapping[str, Any], root: Path = PROJECT_ROOT) -> dict[str, bytes]:
    """{path relative to the repo root: bytes} of every bucket's manifest and pipeline file."""
    files: dict[str, bytes] = {}
    for bucket in buckets_of(index):
        folder = f"{PIPELINES_DIR}/{bucket.name}"
        files[f"{folder}/{BUCKET_FILE}"] = dump_bucket(bucket)
        files[f"{folder}/{PIPELINE_FILE}"] = dump_pipeline(bucket, root)
    return files


def write_pipelines(index: Mapping[str, Any], repo: Path, code_root: Path = PROJECT_ROOT) -> list[str]:
    """Write the bucket files under ``repo`` (atomically, only those whose bytes change) and remove
    the folders of buckets that no longer exist (their lock goes with them). Returns what changed."""
    repo = Path(repo)
    files = render_pipelines(index, code_root)
    changed = []
    for rel, data in sorted(files.items()):
        path = repo / rel
        if not path.is_file() or path.read_bytes() != data:
            write_bytes_atomic(path, data)
            changed.append(rel)
    wanted = {Path(rel).parent.name for rel in files}
    folder = repo / PIPELINES_DIR
    if folder.is_dir():
        for stale in sorted(p for p in folder.iterdir() if p.is_dir() and p.name not in wanted):
            shutil.rmtree(stale)
            changed.append(f"{PIPELINES_DIR}/{stale.name}/")
    return changed
