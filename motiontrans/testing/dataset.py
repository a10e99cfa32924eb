"""Synthetic interim sessions (ingest + retarget artifacts) for tests and benchmarks.

They follow ``motiontrans.interim`` exactly, so ``prepare`` cannot tell them from real ones. Images
are either flat frames whose grey level encodes the frame index (so a test can read back which raw
frame a policy step shows) or textured frames (realistic JPEG sizes for benchmarks).
"""

from __future__ import annotations

import functools
import hashlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray
from scipy.spatial.transform import Rotation

from motiontrans.interim import (
    FACTS_FILE,
    FRAMES_FILE,
    IMAGES_FILE,
    IMAGES_SCHEMA,
    ROBOT_FRAMES_SCHEMA,
    TRAJECTORY_FILE,
    TRAJECTORY_SCHEMA,
)
from motiontrans.io import atomic_path, write_json_atomic

ImageFn = Callable[[int, int, int], NDArray[np.uint8]]  # (frame_index, width, height) -> BGR


def grey_level(frame_index: int) -> int:
    """The flat grey level of frame ``frame_index`` in :func:`flat_image` (steps of 7, wraps)."""
    return (20 + 7 * frame_index) % 236


def flat_image(frame_index: int, width: int, height: int) -> NDArray[np.uint8]:
    return np.full((height, width, 3), grey_level(frame_index), dtype=np.uint8)


@functools.lru_cache(maxsize=4)
def _texture_parts(
    width: int, height: int
) -> tuple[NDArray[np.float32], NDArray[np.float32], NDArray[np.float32], NDArray[np.int16]]:
    """Per-size pieces of :func:`textured_image`, computed once (frames then cost ~1-2 ms)."""
    s = 224.0 / max(width, height)
    x = np.arange(width, dtype=np.float32) * s
    y = np.arange(height, dtype=np.float32) * s
    diagonal = (128 + 50 * np.sin((x[None, :] + y[:, None]) / 23)).astype(np.float32)
    noise = np.random.default_rng(0).normal(0.0, 10.0, (height, width + 64, 3)).astype(np.int16)
    return x, y, diagonal, noise


def textured_image(frame_index: int, width: int, height: int) -> NDArray[np.uint8]:
    """Smooth colour waves + a moving disc + mild noise: JPEG sizes like a real table scene."""
    x, y, diagonal, noise = _texture_parts(width, height)
    phase = frame_index * 0.1
    img = np.empty((height, width, 3), dtype=np.float32)
    img[..., 0] = 128 + 60 * np.sin(x / 13 + phase)[None, :]
    img[..., 1] = 128 + 60 * np.cos(y / 17 - phase / 2)[:, None]
    img[..., 2] = diagonal
    shift = (frame_index * 7) % 64
    img += noise[:, shift : shift + width]
    centre = (int(width / 2 + width / 4 * np.sin(phase)), height // 2)
    cv2.circle(img, centre, max(2, height // 8), (40.0, 40.0, 240.0), -1)
    return np.clip(img, 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class Trajectory:
    t_ns: NDArray[np.int64]
    position: NDArray[np.float64]  # (N, 3)
    quat_xyzw: NDArray[np.float64]  # (N, 4)
    hand: NDArray[np.float64]  # (N, 6)
    residual: NDArray[np.float64] | None = None
    reachable: NDArray[np.bool_] | None = None


def default_trajectory(n: int, fps: float, *, seed: int = 0, t0_ns: int = 1_000_000_000) -> Trajectory:
    """A smooth reach: position drifts and sways, the wrist turns about a tilted axis, fingers close."""
    rng = np.random.default_rng(seed)
    t = np.arange(n) / fps
    p0 = np.array([0.05, 0.10, 0.45]) + rng.normal(0, 0.02, 3)
    position = p0 + np.stack([0.10 * t, 0.03 * np.sin(2 * t), -0.05 * t], axis=1)
    axis = np.array([0.3, 1.0, 0.2]) / np.linalg.norm([0.3, 1.0, 0.2])
    rotvec = (0.4 * np.sin(1.5 * t) + 0.2)[:, None] * axis
    base = Rotation.from_euler("xyz", rng.uniform(-0.5, 0.5, 3))
    quat = (base * Rotation.from_rotvec(rotvec)).as_quat()
    hand = np.clip(0.2 + 0.5 * t[:, None] * np.linspace(0.5, 1.0, 6)[None, :], 0.0, 1.4)
    t_ns = t0_ns + np.rint(t * 1e9).astype(np.int64)
    return Trajectory(t_ns=t_ns, position=position, quat_xyzw=quat, hand=hand)


def robot_base_camera(seed: int = 0) -> NDArray[np.float64]:
    """A camera looking down at the table from in front of the robot (varies a little by seed)."""
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", [-2.2, 0.0, -1.57 + 0.01 * seed]).as_matrix()
    T[:3, 3] = [0.0, 0.4 + 0.001 * seed, 0.5]
    return T


def franka_q(n: int, fps: float, *, seed: int = 0) -> NDArray[np.float64]:
    """Smooth, deterministic Franka joint positions (rad) for ``n`` samples at ``fps``."""
    rng = np.random.default_rng(1000 + seed)
    t = np.arange(n) / fps
    home = np.array([0.0, -0.3, 0.0, -2.2, 0.0, 2.0, 0.8])
    return home + 0.1 * np.sin(t[:, None] + rng.uniform(0, 3, 7))


def _robot_frames(traj: Trajectory, fps: float, seed: int, image_index_offset: int) -> pa.Table:
    """Ingest's robot timeline (ROBOT_FRAMES_SCHEMA); prepare reads its franka_q. The flange and
    action columns are placeholders: prepare takes the poses from the retarget trajectory."""
    n = len(traj.t_ns)
    flange = np.tile([0.45, 0.0, 0.3], (n, 1))
    quat = np.tile([1.0, 0.0, 0.0, 0.0], (n, 1))
    return pa.Table.from_pydict(
        {
            "frame_index": pa.array(np.arange(n, dtype=np.int32)),
            "t_ns": pa.array(traj.t_ns.astype(np.int64)),
            "image_index": pa.array(np.arange(n, dtype=np.int32) + image_index_offset),
            "franka_q": _list_array(franka_q(n, fps, seed=seed), 7),
            "flange_position": _list_array(flange, 3),
            "flange_quat_xyzw": _list_array(quat, 4),
            "hand_joints": _list_array(traj.hand, 6),
            "action_flange_position": _list_array(flange, 3),
            "action_flange_quat_xyzw": _list_array(quat, 4),
            "action_hand_joints": _list_array(traj.hand, 6),
        },
        schema=ROBOT_FRAMES_SCHEMA,
    )


def _list_array(values: NDArray[np.float64], width: int) -> pa.Array:
    return pa.FixedSizeListArray.from_arrays(
        pa.array(np.ascontiguousarray(values, np.float64).reshape(-1)), width
    )


def write_session(
    ingest_root: Path,
    retarget_root: Path,
    session_id: str,
    *,
    kind: str = "human",
    task: str = "pick_cup",
    prompt: str | None = None,
    scene: str = "lab_table",
    n_frames: int = 30,
    fps: float | None = None,
    width: int = 64,
    height: int = 48,
    trajectory: Trajectory | None = None,
    image_fn: ImageFn = flat_image,
    jpeg_quality: int = 95,
    seed: int = 0,
    extra_facts: dict[str, Any] | None = None,
    image_index_offset: int = 0,
) -> tuple[Path, Path]:
    """Write ``ingest_root/<id>/`` and ``retarget_root/<id>/``; returns the two session folders.

    ``image_index_offset``: the raw camera frame number of the first kept frame (the frames ingest
    trimmed before it)."""
    fps = fps if fps is not None else (30.0 if kind == "human" else 20.0)
    traj = trajectory if trajectory is not None else default_trajectory(n_frames, fps, seed=seed)
    n = len(traj.t_ns)
    ingest_dir, retarget_dir = Path(ingest_root) / session_id, Path(retarget_root) / session_id
    jpegs = []
    for i in range(n):
        ok, buf = cv2.imencode(".jpg", image_fn(i, width, height), [cv2.IMWRITE_JPEG_QUALITY, jpeg_quality])
        assert ok
        jpegs.append(buf.tobytes())
    images = pa.Table.from_pydict(
        {
            "frame_index": pa.array(np.arange(n, dtype=np.int32)),
            "t_ns": pa.array(traj.t_ns.astype(np.int64)),
            "image_index": pa.array(np.arange(n, dtype=np.int32) + image_index_offset),
            "jpeg": pa.array(jpegs, type=pa.binary()),
        },
        schema=IMAGES_SCHEMA,
    )
    residual = traj.residual if traj.residual is not None else np.zeros(n)
    reachable = traj.reachable if traj.reachable is not None else np.ones(n, dtype=bool)
    trajectory_table = pa.Table.from_pydict(
        {
            "frame_index": pa.array(np.arange(n, dtype=np.int32)),
            "t_ns": pa.array(traj.t_ns.astype(np.int64)),
            "wrist_position": _list_array(traj.position, 3),
            "wrist_quat_xyzw": _list_array(traj.quat_xyzw, 4),
            "hand_joints": _list_array(traj.hand, 6),
            "retarget_residual": pa.array(np.asarray(residual, dtype=np.float64)),
            "reachable": pa.array(np.asarray(reachable, dtype=bool)),
        },
        schema=TRAJECTORY_SCHEMA,
    )
    ingest_dir.mkdir(parents=True, exist_ok=True)
    retarget_dir.mkdir(parents=True, exist_ok=True)
    with atomic_path(ingest_dir / IMAGES_FILE) as tmp:
        pq.write_table(images, tmp)
    with atomic_path(retarget_dir / TRAJECTORY_FILE) as tmp:
        pq.write_table(trajectory_table, tmp)
    if kind == "robot":
        with atomic_path(ingest_dir / FRAMES_FILE) as tmp:
            pq.write_table(_robot_frames(traj, fps, seed, image_index_offset), tmp)
    source = f"{session_id}.mcap"
    facts = {
        "session_id": session_id,
        "session_kind": kind,
        "task_name": task,
        "task_prompt": prompt if prompt is not None else task.replace("_", " "),
        "scene": scene,
        "source_file": source,
        "source_sha256": hashlib.sha256(source.encode()).hexdigest(),
        "image_width": width,
        "image_height": height,
        "camera_fps": fps,
        "n_frames": n,
        "quality": {"dropped_frames": 0, "repaired_timestamps": 0},
        "T_base_camera": robot_base_camera(seed).tolist() if kind == "robot" else None,
        **(extra_facts or {}),
    }
    write_json_atomic(ingest_dir / FACTS_FILE, facts)
    write_json_atomic(
        retarget_dir / FACTS_FILE,
        {"session_id": session_id, "residual_mean": float(np.mean(residual)), "unreachable_share": 0.0},
    )
    return ingest_dir, retarget_dir
