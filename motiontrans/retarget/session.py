"""One ingest session -> one retargeted trajectory (``TRAJECTORY_SCHEMA``) and its facts.

- Human sessions: OpenXR joints (VR world) -> camera frame through the calibration and the head
  pose of each frame -> MANO keypoints -> stabilised wrist frame -> robot hand base pose (camera
  frame) and hand joints by the configured retargeting method; per-frame fingertip residuals; Franka
  reachability through the nominal camera placement.
- Robot sessions: flange poses (base frame) -> camera frame through the recorded extrinsic
  ``T_base_camera`` -> hand base through the mounting; hand joints are already canonical radians;
  residual 0 and reachable (recorded on the robot).
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import ArrayLike

from motiontrans.config import to_mapping
from motiontrans.errors import SessionError
from motiontrans.geometry import FloatArray, pose_matrix
from motiontrans.interim import (
    HAND_JOINT_ORDER,
    HUMAN_FRAMES_SCHEMA,
    INTERIM_FORMAT_VERSION,
    ROBOT_FRAMES_SCHEMA,
    TRAJECTORY_SCHEMA,
)
from motiontrans.retarget.config import RetargetConfig
from motiontrans.retarget.frames import human_hand_in_camera, robot_hand_base_in_camera
from motiontrans.retarget.openhand import open_at_rest, rest_reference
from motiontrans.retarget.placement import grasp_centre_offset, palm_length, shifted
from motiontrans.retarget.reach import Reachability, check_reachability
from motiontrans.retarget.retargeter import HandRetargeter
from motiontrans.robots import params as P
from motiontrans.robots.hand_units import model_q_from_hardware_rad
from motiontrans.robots.kinematics import FrankaKinematics
from motiontrans.robots.portable import dot, quat_from_matrix

RETARGET_FACTS_FORMAT = "motiontrans.retarget.facts"


@dataclass(frozen=True)
class Calibration:
    """What the retarget stage needs from a calibrate-stage result."""

    session_id: str
    vr_to_camera: FloatArray | None  # T_camera_headset (4x4); None when calibration failed outright
    passed: bool
    source: str
    failure: str = ""  # why the calibration did not pass (from its ``failures``)


def load_calibration(path: Path | str) -> Calibration:
    path = Path(path)
    try:
        data = json.loads(path.read_text())
        failure = "; ".join(str(f) for f in data.get("failures", []))
        if data.get("vr_to_camera") is None and data.get("passed") is False:
            # A failure record (``motiontrans calibrate --record-failure``): nothing to transform with.
            return Calibration(str(data.get("session_id", "")), None, False, path.name, failure)
        T = np.asarray(data["vr_to_camera"], dtype=np.float64)
    except (OSError, ValueError, KeyError, TypeError, AttributeError) as exc:
        raise SessionError(path, f"not a readable calibration JSON ({exc})", code="bad_calibration") from None
    if T.shape != (4, 4) or not np.all(np.isfinite(T)) or not np.allclose(T[3], [0, 0, 0, 1]):
        raise SessionError(path, "vr_to_camera is not a 4x4 rigid transform", code="bad_calibration")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6) or np.linalg.det(R) < 0:
        raise SessionError(path, "vr_to_camera rotation is not orthonormal", code="bad_calibration")
    return Calibration(str(data.get("session_id", "")), T, bool(data.get("passed", True)), path.name, failure)


def load_calibrations(path: Path | str | None) -> dict[str, Calibration]:
    """A calibration JSON file, or a directory of them, keyed by calibration session id."""
    if path is None:
        return {}
    path = Path(path)
    files = sorted(path.glob("*.json")) if path.is_dir() else [path]
    out: dict[str, Calibration] = {}
    for f in files:
        cal = load_calibration(f)
        out[cal.session_id] = cal
    return out


def pick_calibration(calibrations: dict[str, Calibration], wanted: str) -> Calibration | str:
    """The calibration for a session (by its ``calibration_session_id``), or why there is none."""
    if not calibrations:
        return "human session needs a calibration (--calibration) and none was given"
    if wanted:
        if wanted in calibrations:
            return calibrations[wanted]
        return f"calibration session {wanted!r} not among the given ones ({', '.join(sorted(calibrations))})"
    if len(calibrations) == 1:
        return next(iter(calibrations.values()))
    return "session names no calibration session and several calibrations were given"


# ----------------------------------------------------------------------------------------------


def read_frames(path: Path | str, kind: str, session_id: str | None = None) -> pa.Table:
    """frames.parquet of one session, checked against the interim schema of its kind."""
    path = Path(path)
    schema = HUMAN_FRAMES_SCHEMA if kind == "human" else ROBOT_FRAMES_SCHEMA
    try:
        table = pq.read_table(path)
    except (OSError, pa.ArrowException) as exc:
        raise SessionError(
            path, f"cannot read frames ({exc})", code="bad_frames", session_id=session_id
        ) from None
    missing = [n for n in schema.names if n not in table.column_names]
    if missing:
        raise SessionError(
            path, f"frames lack columns {', '.join(missing)}", code="bad_frames", session_id=session_id
        )
    return table


def _column(table: pa.Table, name: str, width: int | None = None) -> np.ndarray:
    col = table.column(name).combine_chunks()
    if width is None:
        return col.to_numpy(zero_copy_only=False)
    values = np.asarray(col.flatten().to_numpy(zero_copy_only=False), dtype=np.float64)
    if values.size != len(table) * width:
        raise ValueError(f"column {name}: expected {width} values a row")
    return values.reshape(len(table), width)


def _continuous_quaternions(quat: FloatArray) -> FloatArray:
    """Flip signs so that consecutive quaternions have a positive dot product (same rotations)."""
    q = quat.copy()
    for t in range(1, len(q)):
        if dot(q[t], q[t - 1]) < 0:
            q[t] = -q[t]
    return q


def trajectory_table(
    frame_index: ArrayLike,
    t_ns: ArrayLike,
    T_camera_handbase: ArrayLike,
    hand_joints: ArrayLike,
    residual: ArrayLike,
    reachable: ArrayLike,
) -> pa.Table:
    """A ``TRAJECTORY_SCHEMA`` table."""
    T = np.asarray(T_camera_handbase, dtype=np.float64)
    N = len(T)
    if N:
        # element-wise Markley (scipy's from_matrix runs a LAPACK SVD on a matrix ulps off orthogonal)
        pos, quat = T[:, :3, 3].copy(), quat_from_matrix(T[:, :3, :3])
        quat = _continuous_quaternions(quat)
    else:
        pos, quat = np.zeros((0, 3)), np.zeros((0, 4))

    def lists(a: ArrayLike, n: int) -> pa.Array:
        return pa.array(list(np.asarray(a, dtype=np.float64).reshape(N, n)), type=pa.list_(pa.float64(), n))

    return pa.Table.from_arrays(
        [
            pa.array(np.asarray(frame_index, dtype=np.int32), pa.int32()),
            pa.array(np.asarray(t_ns, dtype=np.int64), pa.int64()),
            lists(pos, 3).cast(TRAJECTORY_SCHEMA.field("wrist_position").type),
            lists(quat, 4).cast(TRAJECTORY_SCHEMA.field("wrist_quat_xyzw").type),
            lists(hand_joints, 6).cast(TRAJECTORY_SCHEMA.field("hand_joints").type),
            pa.array(np.asarray(residual, dtype=np.float64), pa.float64()),
            pa.array(np.asarray(reachable, dtype=bool), pa.bool_()),
        ],
        schema=TRAJECTORY_SCHEMA,
    )


def write_trajectory(path: Path | str, table: pa.Table) -> None:
    """Deterministic parquet (fixed options; no timestamps in the file)."""
    pq.write_table(table, path, compression="zstd", use_dictionary=False, write_statistics=False)


# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class SessionRetarget:
    table: pa.Table
    facts: dict[str, Any]  # retarget-specific facts (merged into the session facts by the stage)


def _stats(values: FloatArray) -> dict[str, float]:
    if len(values) == 0:
        return {"mean": 0.0, "median": 0.0, "p95": 0.0, "max": 0.0}
    return {
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
        "max": float(np.max(values)),
    }


def _matrix(T: FloatArray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(T)]


def _reach_facts(reach: Reachability | None, T_base_camera: FloatArray | None, source: str) -> dict[str, Any]:
    if reach is None:
        return {
            "checked": False,
            "camera_placement": source,
            "unreachable_frames": 0,
            "unreachable_share": 0.0,
        }
    return {
        "checked": True,
        "camera_placement": source,
        "T_base_camera": _matrix(T_base_camera) if T_base_camera is not None else None,
        "unreachable_frames": int((~reach.reachable).sum()),
        "unreachable_share": reach.unreachable_share,
        "position_error_m": _stats(reach.position_error),
        "rotation_error_rad": _stats(reach.rotation_error),
    }


def retarget_human(
    frames: pa.Table,
    calibration: Calibration,
    config: RetargetConfig,
    retargeter: HandRetargeter | None = None,
    franka: FrankaKinematics | None = None,
) -> SessionRetarget:
    """Retarget one human session's frames (``HUMAN_FRAMES_SCHEMA``)."""
    if calibration.vr_to_camera is None:  # the stage rejects such sessions before they get here
        raise ValueError("retarget_human needs a calibration with vr_to_camera")
    N = len(frames)
    joints = _column(frames, "hand_positions", 26 * 3).reshape(N, 26, 3)
    head = (
        pose_matrix(_column(frames, "head_position", 3), _column(frames, "head_quat_xyzw", 4))
        if N
        else np.zeros((0, 4, 4))
    )
    if not (np.all(np.isfinite(joints)) and np.all(np.isfinite(head))):
        raise ValueError("non-finite hand joints or head poses")
    retargeter = retargeter or HandRetargeter(config.method, config.solver)
    if N:
        _, T_cam_hb, kp_hb = human_hand_in_camera(
            joints, head, calibration.vr_to_camera, config.alignment.rotation()
        )
    else:
        T_cam_hb, kp_hb = np.zeros((0, 4, 4)), np.zeros((0, 21, 3))
    offset = np.zeros(3)
    if config.alignment.placement == "grasp_centre":
        # after the keypoints are taken into the hand base: the objective's wrist -> tip vectors do
        # not move with the frame, only the commanded hand base does (and its reachability)
        offset = grasp_centre_offset(kp_hb, config.alignment.placement_share)
        T_cam_hb = shifted(T_cam_hb, offset)
    placement_facts = {
        "placement": config.alignment.placement,
        "share": config.alignment.placement_share if config.alignment.placement == "grasp_centre" else 0.0,
        "palm_length_m": palm_length(kp_hb),
        "offset_m": [float(v) for v in offset],
    }
    result = retargeter.retarget(kp_hb)
    t_ns = _column(frames, "t_ns")
    q = result.q
    open_facts: dict[str, Any] = {"enabled": config.method.open_at_rest_s > 0}
    if config.method.open_at_rest_s > 0:
        # after the objective (and its residual): a joint-space zero, not a different fit
        rest = rest_reference(result.q, t_ns, config.method.open_at_rest_s)
        q = open_at_rest(result.q, rest)
        open_facts.update(window_s=config.method.open_at_rest_s, rest_q=[float(v) for v in rest])
    reach = None
    T_base_camera = None
    if config.reachability.enabled and N:
        T_base_camera = config.reachability.T_base_camera()
        reach = check_reachability(T_cam_hb, T_base_camera, config.reachability, franka)
    reachable = reach.reachable if reach is not None else np.ones(N, dtype=bool)
    table = trajectory_table(
        _column(frames, "frame_index"),
        t_ns,
        T_cam_hb,
        q,
        result.residual,
        reachable,
    )
    facts = {
        "calibration_session_id": calibration.session_id,
        "calibration_source": calibration.source,
        "calibration_passed": calibration.passed,
        "residual_m": _stats(result.residual),
        "residual_raw_m": _stats(result.residual_raw),
        "solver": {
            "schedule": result.stats.schedule,
            "sweeps": result.stats.sweeps,
            "newton_steps": result.stats.newton_steps,
            "converged": result.stats.converged,
            "final_step_rad": result.stats.final_step,
        },
        "repaired_frames": int(np.asarray(_column(frames, "hand_repaired"), dtype=bool).sum()) if N else 0,
        "open_at_rest": open_facts,
        "hand_base_placement": placement_facts,
        "reachability": _reach_facts(reach, T_base_camera, "nominal"),
        "unreachable_share": reach.unreachable_share if reach is not None else 0.0,
    }
    return SessionRetarget(table, facts)


def retarget_robot(frames: pa.Table, T_base_camera: ArrayLike) -> SessionRetarget:
    """Robot session frames (``ROBOT_FRAMES_SCHEMA``) into the camera frame and trajectory format."""
    N = len(frames)
    T_bc = np.asarray(T_base_camera, dtype=np.float64)
    if T_bc.shape != (4, 4) or not np.all(np.isfinite(T_bc)):
        raise ValueError("T_base_camera is not a finite 4x4 matrix")
    if N:
        T_base_flange = pose_matrix(
            _column(frames, "flange_position", 3), _column(frames, "flange_quat_xyzw", 4)
        )
        T_cam_hb = robot_hand_base_in_camera(T_base_flange, T_bc)
        # Recorded in the hand's hardware radians; the pipeline uses the model's joint angles.
        q = model_q_from_hardware_rad(_column(frames, "hand_joints", 6))
    else:
        T_cam_hb, q = np.zeros((0, 4, 4)), np.zeros((0, 6))
    if not (np.all(np.isfinite(T_cam_hb)) and np.all(np.isfinite(q))):
        raise ValueError("non-finite flange poses or hand joints")
    table = trajectory_table(
        _column(frames, "frame_index"),
        _column(frames, "t_ns"),
        T_cam_hb,
        q,
        np.zeros(N),
        np.ones(N, dtype=bool),
    )
    facts = {
        "residual_m": _stats(np.zeros(0)),
        "reachability": _reach_facts(None, T_bc, "recorded on the robot"),
        "unreachable_share": 0.0,
    }
    return SessionRetarget(table, facts)


def base_facts(ingest_facts: dict[str, Any], config: RetargetConfig) -> dict[str, Any]:
    """Facts every retarget output carries, copied from ingest and the configuration."""
    keys = ("session_id", "session_kind", "task_name", "task_prompt", "scene", "source_file", "source_sha256")
    out: dict[str, Any] = {k: ingest_facts.get(k) for k in keys}
    out.update(
        {
            "format": RETARGET_FACTS_FORMAT,
            "interim_format_version": INTERIM_FORMAT_VERSION,
            "ingest_status": ingest_facts.get("status"),
            "hand_joint_order": list(HAND_JOINT_ORDER),
            "wrist_frame": "robot hand base in the camera frame (OpenCV optical)",
            "T_stabwrist_handbase": _matrix(P.T_STABWRIST_HANDBASE),
            "hand_alignment": _matrix(config.alignment.rotation()),  # human sessions: R_align
            "T_flange_handbase": _matrix(P.T_FLANGE_HANDBASE),
            "config": to_mapping(config),
        }
    )
    return out
