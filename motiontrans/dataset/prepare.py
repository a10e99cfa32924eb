"""One interim session -> one prepared episode (slowed, resampled, cropped + resized JPEGs).

Inputs (``motiontrans.interim``): ``ingest/<id>/images.parquet`` + ``facts.json`` (+
``frames.parquet`` for a robot session: its ``franka_q``) and ``retarget/<id>/trajectory.parquet``
(+ ``facts.json`` when present). Output: a folder with
``episode.json``, ``frames.parquet`` and ``images.parquet`` (``schema.PREPARED_*``), written
atomically. Each raw frame that some policy step shows is decoded exactly once; steps that show the
same raw frame share its encoded bytes. A frame that does not decode rejects the session (a
``prepare: rejected`` marker, see :class:`SessionDataError`) instead of failing the stage.
"""

from __future__ import annotations

import hashlib
import json
import logging
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq

from motiontrans.dataset import timeline
from motiontrans.dataset.images import ImageTransform, decode_bgr
from motiontrans.dataset.schema import (
    EMBODIMENTS,
    PREPARED_EPISODE_FILE,
    PREPARED_FORMAT_VERSION,
    PREPARED_FRAMES_FILE,
    PREPARED_FRAMES_SCHEMA,
    PREPARED_IMAGES_FILE,
    PREPARED_IMAGES_SCHEMA,
)
from motiontrans.errors import SessionError
from motiontrans.interim import FACTS_FILE, IMAGES_FILE, INGEST_FACT_KEYS, TRAJECTORY_FILE
from motiontrans.interim import FRAMES_FILE as INGEST_FRAMES_FILE
from motiontrans.io import atomic_dir, write_json_atomic

log = logging.getLogger(__name__)

# The ingest facts prepare relies on (all declared in the interim format).
REQUIRED_FACTS: tuple[str, ...] = tuple(
    key
    for key in INGEST_FACT_KEYS
    if key
    not in (
        "interim_format_version",
        "camera_K",
        "status",
        "reason",
        "counts",
        "calibration_session_id",
        "T_base_camera",
    )
)

# Parquet writer settings shared by every table we write: fixed, so reruns give the same bytes.
PARQUET_OPTIONS: dict[str, Any] = {"compression": "zstd", "compression_level": 3, "write_statistics": True}


@dataclass(frozen=True)
class PreparedEpisode:
    meta: dict[str, Any]  # episode.json
    frames: pa.Table  # PREPARED_FRAMES_SCHEMA
    jpegs: list[bytes]  # one per frame, same order

    @property
    def session_id(self) -> str:
        return str(self.meta["session_id"])

    @property
    def skipped(self) -> bool:
        return self.meta.get("status", "ok") != "ok"


class SessionDataError(SessionError):
    """The session's recorded content is unusable: the session is rejected, the stage goes on.

    Only for content that reaches prepare as recorded, unchecked by an earlier stage of ours (the
    JPEG bytes, copied untouched by ingest). Everything else prepare reads was computed by our own
    stages, so a bad value there is a bug or an I/O fault and stays a loud :class:`SessionError`.
    """


@dataclass(frozen=True)
class PrepareConfig:
    """Params section ``prepare`` (the per-session stage ``prepare``)."""

    fps: float = 10.0  # policy rate
    human_slowdown: float = 2.25  # human motion played this many times slower
    task_slowdown: Mapping[str, float] = field(default_factory=lambda: MappingProxyType({}))  # per human task
    crop_width: int = 640  # centre crop, given at the reference size and scaled with the frame
    crop_height: int = 480
    crop_reference_width: int = 1280
    crop_reference_height: int = 720
    image_width: int = 224  # output size after the crop
    image_height: int = 224
    jpeg_quality: int = 90
    interpolation: Literal["area", "linear", "cubic"] = "area"

    def __post_init__(self) -> None:
        if self.fps <= 0:
            raise ValueError("fps must be positive")
        factors = [self.human_slowdown, *self.task_slowdown.values()]
        if any(f <= 0 for f in factors):
            raise ValueError("slowdown factors must be positive")
        self.transform()  # validates the image fields

    def slowdown_for(self, kind: str, task: str) -> float:
        """How many times slower the session's motion is played: robot sessions never slow down."""
        if kind == "robot":
            return 1.0
        return float(self.task_slowdown.get(task, self.human_slowdown))

    def transform(self) -> ImageTransform:
        """The image part of the config as the dataset package's transform."""
        return ImageTransform(
            crop_width=self.crop_width,
            crop_height=self.crop_height,
            reference_width=self.crop_reference_width,
            reference_height=self.crop_reference_height,
            out_width=self.image_width,
            out_height=self.image_height,
            jpeg_quality=self.jpeg_quality,
            interpolation=self.interpolation,
        )


def _fail(path: Path, problem: str, code: str, session_id: str | None = None) -> SessionError:
    return SessionError(path, problem, code=f"prepare.{code}", session_id=session_id)


def read_facts(path: Path, required: tuple[str, ...] = ()) -> dict[str, Any]:
    try:
        facts = json.loads(path.read_text())
    except FileNotFoundError:
        raise _fail(path, "file is missing", "missing_file") from None
    except json.JSONDecodeError as exc:
        raise _fail(path, f"not valid JSON: {exc}", "bad_facts") from None
    if not isinstance(facts, dict):
        raise _fail(path, "facts must be a JSON object", "bad_facts")
    missing = [k for k in required if k not in facts]
    if missing:
        raise _fail(path, f"missing key(s) {', '.join(missing)}", "bad_facts", facts.get("session_id"))
    return facts


def _read_table(path: Path, columns: list[str], session_id: str) -> pa.Table:
    try:
        return pq.read_table(path, columns=columns)
    except FileNotFoundError:
        raise _fail(path, "file is missing", "missing_file", session_id) from None
    except (pa.ArrowInvalid, KeyError) as exc:
        raise _fail(path, f"unreadable or missing columns: {exc}", "bad_table", session_id) from None


def _fixed_list(table: pa.Table, name: str, width: int) -> np.ndarray:
    values = table.column(name).combine_chunks().flatten().to_numpy(zero_copy_only=False)
    return np.asarray(values, dtype=np.float64).reshape(-1, width)


def prepare_session(ingest_dir: Path, retarget_dir: Path, config: PrepareConfig) -> PreparedEpisode:
    """Prepare one session under ``config``.

    A session whose recorded data turns out unusable here (:class:`SessionDataError`) comes back as a
    ``prepare: rejected`` marker with the reason, like a session ingest rejected; any other problem
    raises."""
    try:
        return _prepare(Path(ingest_dir), Path(retarget_dir), config)
    except SessionDataError as exc:
        log.warning("rejected %s", exc.one_line())
        facts = read_facts(Path(ingest_dir) / FACTS_FILE, ("session_id",))
        return skipped_episode(str(facts["session_id"]), "prepare: rejected", exc.one_line(), facts)


def _prepare(ingest_dir: Path, retarget_dir: Path, config: PrepareConfig) -> PreparedEpisode:
    facts, retarget_facts = _read_stage_facts(ingest_dir, retarget_dir)
    sid = str(facts["session_id"])
    # Sessions ingest or retarget set aside (dropped, rejected) become a "skipped" marker, not an
    # error: the per-session DAG goes on and the shards list them with their reason.
    for stage, stage_facts in (("ingest", facts), ("retarget", retarget_facts)):
        status = stage_facts.get("status", "ok")
        if status != "ok":
            return skipped_episode(sid, f"{stage}: {status}", str(stage_facts.get("reason", "")), facts)
    facts = read_facts(ingest_dir / FACTS_FILE, REQUIRED_FACTS)
    kind = facts["session_kind"]
    if kind not in EMBODIMENTS:
        raise _fail(
            ingest_dir / FACTS_FILE, f"session_kind {kind!r} is not one of {EMBODIMENTS}", "bad_facts", sid
        )
    factor = config.slowdown_for(kind, str(facts["task_name"]))
    traj = _read_trajectory(retarget_dir / TRAJECTORY_FILE, sid)
    res = timeline.resample(traj.t_ns, traj.position, traj.quat, traj.hand, fps=config.fps, slowdown=factor)
    shown = _shown_images(ingest_dir / IMAGES_FILE, res.source_t_ns, config.transform(), sid)
    robot = kind == "robot"
    arm = (
        _franka_q(ingest_dir / INGEST_FRAMES_FILE, traj, config.fps, factor, len(res), sid) if robot else None
    )
    frames = _frames_table(res, traj, shown, arm)
    meta = _episode_meta(facts, retarget_facts, config, factor, traj, shown, len(res))
    meta["T_base_camera"] = _base_camera(ingest_dir / FACTS_FILE, facts, sid) if robot else None
    return PreparedEpisode(meta=meta, frames=frames, jpegs=shown.jpegs)


def _franka_q(
    frames_path: Path, traj: _Trajectory, fps: float, factor: float, n_steps: int, sid: str
) -> np.ndarray:
    """The arm's joint positions on the policy grid: linear between the raw samples around each
    step's source time, as the hand joints are (ingest's robot timeline carries them)."""
    table = _read_table(frames_path, ["t_ns", "franka_q"], sid)
    t_ns = table.column("t_ns").to_numpy().astype(np.int64)
    if table.num_rows == 0 or np.any(np.diff(t_ns) <= 0):
        raise _fail(frames_path, "t_ns empty or not strictly increasing", "bad_timestamps", sid)
    q = _fixed_list(table, "franka_q", 7)
    if not np.isfinite(q).all():
        raise _fail(frames_path, "non-finite franka_q", "non_finite", sid)
    rel_s = (t_ns - traj.t_ns[0]).astype(np.float64) / 1e9  # the trajectory's clock, as resample's
    query_s = timeline.raw_offsets_s(n_steps, fps, factor)
    return np.stack([np.interp(query_s, rel_s, q[:, j]) for j in range(q.shape[1])], axis=1)


def _base_camera(facts_path: Path, facts: dict[str, Any], sid: str) -> list[list[float]]:
    value = facts.get("T_base_camera")
    T = np.asarray(value if value is not None else np.nan, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise _fail(facts_path, "robot session without a finite 4x4 T_base_camera", "bad_facts", sid)
    return [[float(x) for x in row] for row in T]


def _read_stage_facts(ingest_dir: Path, retarget_dir: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """Ingest's and retarget's facts of one session (they must name the same session)."""
    facts = read_facts(ingest_dir / FACTS_FILE, ("session_id",))
    sid = str(facts["session_id"])
    retarget_facts_path = retarget_dir / FACTS_FILE
    retarget_facts = read_facts(retarget_facts_path) if retarget_facts_path.exists() else {}
    if retarget_facts.get("session_id", sid) != sid:
        raise _fail(
            retarget_facts_path, f"session id {retarget_facts['session_id']!r} != {sid!r}", "mismatch", sid
        )
    return facts, retarget_facts


@dataclass(frozen=True)
class _Trajectory:
    """The retargeted trajectory, checked: increasing times, finite values, unit quaternions."""

    t_ns: np.ndarray
    position: np.ndarray
    quat: np.ndarray  # normalised
    hand: np.ndarray
    residual: np.ndarray
    reachable: np.ndarray
    rows: int


def _read_trajectory(traj_path: Path, sid: str) -> _Trajectory:
    columns = [
        "frame_index",
        "t_ns",
        "wrist_position",
        "wrist_quat_xyzw",
        "hand_joints",
        "retarget_residual",
        "reachable",
    ]
    traj = _read_table(traj_path, columns, sid)
    if traj.num_rows == 0:
        raise _fail(traj_path, "trajectory is empty", "empty", sid)
    t_ns = traj.column("t_ns").to_numpy().astype(np.int64)
    if np.any(np.diff(t_ns) <= 0):
        bad = int(np.argmax(np.diff(t_ns) <= 0))
        raise _fail(traj_path, f"t_ns not strictly increasing at row {bad + 1}", "bad_timestamps", sid)
    position = _fixed_list(traj, "wrist_position", 3)
    quat = _fixed_list(traj, "wrist_quat_xyzw", 4)
    hand = _fixed_list(traj, "hand_joints", 6)
    residual = traj.column("retarget_residual").to_numpy().astype(np.float64)
    if not all(np.isfinite(a).all() for a in (position, quat, hand, residual)):
        raise _fail(traj_path, "non-finite wrist pose, hand joints or residual", "non_finite", sid)
    norms = np.linalg.norm(quat, axis=1)
    if np.any(np.abs(norms - 1.0) > 1e-3):
        raise _fail(traj_path, "quaternions are not unit (|q| off by > 1e-3)", "bad_quaternion", sid)
    reachable = traj.column("reachable").to_numpy(zero_copy_only=False).astype(bool)
    return _Trajectory(t_ns, position, quat / norms[:, None], hand, residual, reachable, int(traj.num_rows))


@dataclass(frozen=True)
class _ShownImages:
    """The image each policy step shows: its prepared JPEG and the raw camera frame it came from."""

    jpegs: list[bytes]
    source_frame_index: np.ndarray  # raw camera frame number per step
    crop_box: tuple[int, int, int, int] | None
    distinct: int  # raw frames decoded (each once)
    image_rows: int  # frames ingest kept


def _shown_images(
    images_path: Path, source_t_ns: np.ndarray, transform: ImageTransform, sid: str
) -> _ShownImages:
    """Each step shows the kept camera frame nearest its source time; each such frame is decoded,
    cropped, resized and encoded once."""
    images = _read_table(images_path, ["frame_index", "t_ns", "image_index", "jpeg"], sid)
    if images.num_rows == 0:
        raise _fail(images_path, "no images", "empty", sid)
    image_t = images.column("t_ns").to_numpy().astype(np.int64)
    if np.any(np.diff(image_t) <= 0):
        raise _fail(images_path, "t_ns not strictly increasing", "bad_timestamps", sid)
    image_rows = timeline.nearest_index(image_t, source_t_ns.astype(np.float64))
    jpeg_column = images.column("jpeg")
    encoded: dict[int, bytes] = {}
    crop_box = None
    frame_index = images.column("frame_index").to_numpy()
    raw_frame_index = images.column("image_index").to_numpy()  # the raw camera frame number
    for row in np.unique(image_rows).tolist():
        try:
            raw = decode_bgr(jpeg_column[row].as_py())
        except ValueError:
            # Ingest keeps only frames that decode, so this is an interim output written before that
            # check existed: bad recorded bytes, the session's fault, not a bug of ours.
            raise SessionDataError(
                images_path,
                f"row {row} (frame_index {frame_index[row]}, t_ns {image_t[row]}): JPEG does not decode",
                code="prepare.image_decode",
                session_id=sid,
            ) from None
        if crop_box is None:
            crop_box = transform.crop_box(raw.shape[1], raw.shape[0])
        encoded[row] = transform.encode(transform.apply(raw))
    return _ShownImages(
        jpegs=[encoded[r] for r in image_rows.tolist()],
        source_frame_index=raw_frame_index[image_rows].astype(np.int32),
        crop_box=crop_box,
        distinct=len(encoded),
        image_rows=int(images.num_rows),
    )


def _frames_table(
    res: timeline.Resampled, traj: _Trajectory, shown: _ShownImages, franka_q: np.ndarray | None
) -> pa.Table:
    nearest = res.nearest_sample
    n = len(res)
    arm = _list_array(franka_q, 7) if franka_q is not None else pa.nulls(n, pa.list_(pa.float64(), 7))
    return pa.Table.from_pydict(
        {
            "frame_index": pa.array(np.arange(n, dtype=np.int32)),
            "timestamp": pa.array(res.timestamp),
            "source_t_ns": pa.array(res.source_t_ns),
            "source_frame_index": pa.array(shown.source_frame_index),
            "wrist_position": _list_array(res.position, 3),
            "wrist_quat_xyzw": _list_array(res.quat_xyzw, 4),
            "hand_joints": _list_array(res.hand, 6),
            "retarget_residual": pa.array(traj.residual[nearest]),
            "reachable": pa.array(traj.reachable[nearest]),
            "franka_q": arm,
        },
        schema=PREPARED_FRAMES_SCHEMA,
    )


def _episode_meta(
    facts: dict[str, Any],
    retarget_facts: dict[str, Any],
    config: PrepareConfig,
    factor: float,
    traj: _Trajectory,
    shown: _ShownImages,
    n: int,
) -> dict[str, Any]:
    fps = config.fps
    return {
        "prepared_format_version": PREPARED_FORMAT_VERSION,
        "session_id": str(facts["session_id"]),
        "status": "ok",
        "embodiment": facts["session_kind"],
        "task_name": str(facts["task_name"]),
        "task_prompt": str(facts["task_prompt"]),
        "scene": str(facts["scene"]),
        "source_file": str(facts["source_file"]),
        "source_sha256": str(facts["source_sha256"]),
        "length": n,
        "duration_s": (n - 1) / fps,
        "fps": fps,
        "slowdown": factor,
        "image_width": config.image_width,
        "image_height": config.image_height,
        "jpeg_quality": config.jpeg_quality,
        "crop_box": list(shown.crop_box) if shown.crop_box else None,
        "distinct_images": shown.distinct,
        "raw": {
            "image_width": int(facts["image_width"]),
            "image_height": int(facts["image_height"]),
            "camera_fps": float(facts["camera_fps"]),
            "n_frames": int(facts["n_frames"]),
            "trajectory_rows": traj.rows,
            "image_rows": shown.image_rows,
            "duration_s": float(traj.t_ns[-1] - traj.t_ns[0]) / 1e9,
        },
        "quality": {
            # Everything ingest reported beyond the required keys (quality counters, trims, ...).
            "ingest": {k: v for k, v in facts.items() if k not in REQUIRED_FACTS},
            "retarget": {k: v for k, v in retarget_facts.items() if k != "session_id"},
            "reachable_fraction": float(traj.reachable.mean()),
            "retarget_residual_mean": float(traj.residual.mean()),
            "retarget_residual_max": float(traj.residual.max()),
        },
    }


def skipped_episode(session_id: str, status: str, reason: str, facts: dict[str, Any]) -> PreparedEpisode:
    """A prepared episode with no frames that records why the session is left out."""
    meta = {
        "prepared_format_version": PREPARED_FORMAT_VERSION,
        "session_id": session_id,
        "status": status,
        "reason": reason,
        "embodiment": facts.get("session_kind"),
        "task_name": facts.get("task_name"),
        "length": 0,
    }
    empty = pa.Table.from_pylist([], schema=PREPARED_FRAMES_SCHEMA)
    return PreparedEpisode(meta=meta, frames=empty, jpegs=[])


def _list_array(values: np.ndarray, width: int) -> pa.Array:
    flat = pa.array(np.ascontiguousarray(values, dtype=np.float64).reshape(-1))
    return pa.FixedSizeListArray.from_arrays(flat, width)


def write_prepared(episode: PreparedEpisode, out_dir: Path) -> None:
    """Write the episode folder atomically (the old folder, if any, is swapped out whole)."""
    images = pa.Table.from_pydict(
        {
            "frame_index": pa.array(np.arange(len(episode.jpegs), dtype=np.int32)),
            "jpeg": pa.array(episode.jpegs, type=pa.binary()),
        },
        schema=PREPARED_IMAGES_SCHEMA,
    )
    with atomic_dir(out_dir) as tmp:
        pq.write_table(episode.frames, tmp / PREPARED_FRAMES_FILE, **PARQUET_OPTIONS)
        # JPEG bytes do not compress: store them plainly, one row group of whole images.
        pq.write_table(images, tmp / PREPARED_IMAGES_FILE, compression="none", write_statistics=False)
        # The tables' digests: the shards' content keys, so they need not read every episode's
        # JPEGs again on each run to know which episodes they already hold.
        digests = {
            "frames_sha256": file_sha256(tmp / PREPARED_FRAMES_FILE),
            "images_sha256": file_sha256(tmp / PREPARED_IMAGES_FILE),
        }
        episode.meta.update(digests)  # the caller's episode then says what episode.json says
        write_json_atomic(tmp / PREPARED_EPISODE_FILE, episode.meta)


def file_sha256(path: Path) -> str:
    with open(path, "rb") as handle:
        return hashlib.file_digest(handle, "sha256").hexdigest()


def read_prepared_meta(episode_dir: Path) -> dict[str, Any]:
    meta = read_facts(Path(episode_dir) / PREPARED_EPISODE_FILE, ("session_id", "length"))
    version = meta.get("prepared_format_version")
    if version != PREPARED_FORMAT_VERSION:
        raise _fail(
            Path(episode_dir) / PREPARED_EPISODE_FILE,
            f"prepared format version {version!r}, expected {PREPARED_FORMAT_VERSION}",
            "version",
            meta.get("session_id"),
        )
    return meta


def read_prepared_frames(episode_dir: Path) -> pa.Table:
    return pq.read_table(Path(episode_dir) / PREPARED_FRAMES_FILE, schema=PREPARED_FRAMES_SCHEMA)


def read_prepared_jpegs(episode_dir: Path) -> pa.ChunkedArray:
    return pq.read_table(Path(episode_dir) / PREPARED_IMAGES_FILE, columns=["jpeg"]).column("jpeg")
