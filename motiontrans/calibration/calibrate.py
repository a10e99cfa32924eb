"""VR headset -> ZED camera calibration from one calibration session (paper appendix, "chain-style"
calibration through a ChArUco board).

- T_cam = T_board_camera: the camera pose in the board frame, per image, from ChArUco + PnP.
- T_vr = T_board_headset: the headset pose in the board frame, the inverse of the anchor reading
  T_headset_anchor (the anchor block sits on the board origin, so T_headset_anchor ~ T_headset_board).
- vr_to_camera = T_cam^-1 T_vr = T_camera_headset, fixed because the ZED is rigidly mounted.

The user keeps the head nearly still, but not perfectly, and the anchor is read at another moment
than the images are taken. Both are absorbed through the recorded head poses: the anchor reading
fixes the board in the VR world, ``T_board_world = inv(T_world_headset(t_anchor) @ T_headset_anchor)``,
and each image i then gives its own estimate

    X_i = inv(T_board_camera_i) @ T_board_world @ T_world_headset(t_i)

which are combined robustly (see :mod:`motiontrans.calibration.aggregate`). A VR-world point p
then reaches the camera at time t as ``vr_to_camera @ inv(T_world_headset(t)) @ p``.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from motiontrans.calibration.aggregate import (
    AGGREGATORS,
    AggregationContext,
    FrameObservation,
    median_pose,
    rotation_distance_rad,
)
from motiontrans.calibration.detect import BoardDetector, FrameDetection, reprojection_rms
from motiontrans.calibration.numerics import compose, norm, quat_from_matrix, rotation_from_matrix
from motiontrans.errors import ConfigError, SessionError
from motiontrans.geometry import FloatArray, invert
from motiontrans.io import write_json_atomic

RESULT_FORMAT = "motiontrans.calibration"
RESULT_FORMAT_VERSION = 1


@dataclass(frozen=True)
class CalibrationConfig:
    """The ``calibrate`` params section."""

    min_frames: int = 3  # usable board frames needed at all (fewer: SessionError)
    min_corners: int = 6  # ChArUco corners a frame needs for its pose
    max_frame_reprojection_error_px: float = 2.0  # frames above are dropped as outliers
    max_reprojection_error_px: float = 1.0  # pass limit on the mean per-frame RMS
    outlier_translation_mm: float = 10.0  # frames this far from the median estimate are dropped
    outlier_rotation_deg: float = 2.0
    max_spread_mm: float = 5.0  # pass limit on the per-frame estimates' RMS spread
    max_spread_deg: float = 1.0
    aggregation: str = "median"  # name in motiontrans.calibration.aggregate.AGGREGATORS
    use_head_pose: bool = True  # False: assume a perfectly still head (T_world_headset constant)
    max_head_pose_gap_s: float = 0.1  # an image/anchor time this far outside the head poses is unusable

    def __post_init__(self) -> None:
        if self.min_frames < 1:
            raise ConfigError(f"calibrate.min_frames must be >= 1, got {self.min_frames}")
        if self.min_corners < 4:
            raise ConfigError(f"calibrate.min_corners must be >= 4, got {self.min_corners}")
        for name in (
            "max_frame_reprojection_error_px",
            "max_reprojection_error_px",
            "outlier_translation_mm",
            "outlier_rotation_deg",
            "max_spread_mm",
            "max_spread_deg",
            "max_head_pose_gap_s",
        ):
            if not getattr(self, name) > 0:
                raise ConfigError(f"calibrate.{name} must be > 0, got {getattr(self, name)}")
        AGGREGATORS.get(self.aggregation)  # unknown names fail when the config is built


@dataclass(frozen=True)
class CalibrationResult:
    """One session's calibration; ``to_json`` / ``from_json`` give the artifact file's content."""

    session_id: str
    source: str  # the session file's name
    vr_to_camera: FloatArray  # T_camera_headset (4x4)
    K: FloatArray
    D: FloatArray
    width: int
    height: int
    reprojection_error_px: float  # mean of the used frames' RMS reprojection errors
    chain_reprojection_error_px: float  # RMS through vr_to_camera and the head poses (informative)
    frame_t_ns: tuple[int, ...]
    frame_errors_px: tuple[float | None, ...]  # per image: RMS (None: no pose)
    frame_status: tuple[str, ...]  # per image: "used" or why not
    frames_used: int
    frames_total: int
    spread_mm: float  # RMS distance of the used per-frame estimates from the result (translation)
    spread_deg: float  # RMS angle of the used per-frame estimates from the result
    anchor_t_ns: int
    aggregation: str
    passed: bool
    failures: tuple[str, ...]  # why ``passed`` is False (empty when it passed)
    limits: dict[str, float]

    def to_json(self) -> dict[str, Any]:
        return {
            "format": RESULT_FORMAT,
            "format_version": RESULT_FORMAT_VERSION,
            "session_id": self.session_id,
            "source": self.source,
            "vr_to_camera": _matrix(self.vr_to_camera),
            "vr_to_camera_frames": {"to": "camera", "from": "headset"},
            "intrinsics": {
                "K": _matrix(self.K),
                "D": [float(v) for v in self.D],
                "width": int(self.width),
                "height": int(self.height),
            },
            "reprojection_error_px": float(self.reprojection_error_px),
            "chain_reprojection_error_px": float(self.chain_reprojection_error_px),
            "frame_t_ns": [int(t) for t in self.frame_t_ns],
            "frame_errors_px": [None if e is None else float(e) for e in self.frame_errors_px],
            "frame_status": list(self.frame_status),
            "frames_used": int(self.frames_used),
            "frames_total": int(self.frames_total),
            "spread_mm": float(self.spread_mm),
            "spread_deg": float(self.spread_deg),
            "anchor_t_ns": int(self.anchor_t_ns),
            "aggregation": self.aggregation,
            "passed": bool(self.passed),
            "failures": list(self.failures),
            "limits": {k: float(v) for k, v in sorted(self.limits.items())},
        }

    @classmethod
    def from_json(cls, data: dict[str, Any]) -> CalibrationResult:
        if data.get("format") != RESULT_FORMAT or data.get("format_version") != RESULT_FORMAT_VERSION:
            raise ValueError(
                f"not a {RESULT_FORMAT} v{RESULT_FORMAT_VERSION} file "
                f"(format {data.get('format')!r}, version {data.get('format_version')!r})"
            )
        intr = data["intrinsics"]
        return cls(
            session_id=data["session_id"],
            source=data["source"],
            vr_to_camera=np.asarray(data["vr_to_camera"], dtype=np.float64),
            K=np.asarray(intr["K"], dtype=np.float64),
            D=np.asarray(intr["D"], dtype=np.float64),
            width=int(intr["width"]),
            height=int(intr["height"]),
            reprojection_error_px=float(data["reprojection_error_px"]),
            chain_reprojection_error_px=float(data["chain_reprojection_error_px"]),
            frame_t_ns=tuple(int(t) for t in data["frame_t_ns"]),
            frame_errors_px=tuple(None if e is None else float(e) for e in data["frame_errors_px"]),
            frame_status=tuple(data["frame_status"]),
            frames_used=int(data["frames_used"]),
            frames_total=int(data["frames_total"]),
            spread_mm=float(data["spread_mm"]),
            spread_deg=float(data["spread_deg"]),
            anchor_t_ns=int(data["anchor_t_ns"]),
            aggregation=data["aggregation"],
            passed=bool(data["passed"]),
            failures=tuple(data["failures"]),
            limits={k: float(v) for k, v in data["limits"].items()},
        )


def _matrix(T: FloatArray) -> list[list[float]]:
    return [[float(v) for v in row] for row in np.asarray(T, dtype=np.float64)]


def write_calibration(path: Path | str, result: CalibrationResult) -> Path:
    """Write the calibration artifact (canonical JSON, atomically)."""
    write_json_atomic(path, result.to_json())
    return Path(path)


def load_calibration(path: Path | str) -> CalibrationResult:
    """Read a calibration artifact written by :func:`write_calibration`."""
    import json

    path = Path(path)
    try:
        return CalibrationResult.from_json(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError) as exc:
        raise SessionError(
            path, f"unreadable calibration file: {exc}", code="calibration_unreadable"
        ) from exc


@dataclass(frozen=True)
class _Inputs:
    session_id: str
    board: Any
    K: FloatArray
    D: FloatArray
    width: int
    height: int
    image_t_ns: tuple[int, ...]
    anchor_t_ns: int
    T_headset_anchor: FloatArray
    head_t_ns: np.ndarray  # (N,) int64, may be empty
    head_poses: FloatArray  # (N, 4, 4)
    session: Any  # for decoding images lazily


def _load_inputs(path: Path) -> _Inputs:
    from motiontrans.recording import read_session

    if not path.is_file():
        raise SessionError(path, "calibration session file not found", code="calibration_missing")
    session = read_session(path)  # strict: raises SessionError for an invalid file
    session_id = session.meta.session_id

    def fail(problem: str, code: str) -> SessionError:
        session.close()
        return SessionError(path, problem, code=code, session_id=session_id)

    if session.board is None:
        raise fail("no charuco_board metadata record", "calibration_no_board")
    if session.calibration is None:
        raise fail("no camera calibration (intrinsics) message", "calibration_no_intrinsics")
    if len(session.anchor) == 0:
        raise fail("no anchor reading on /vr/anchor", "calibration_no_anchor")
    calib = session.calibration
    return _Inputs(
        session_id=session_id,
        board=session.board,
        K=np.asarray(calib.K, dtype=np.float64).reshape(3, 3),
        D=np.asarray(calib.D, dtype=np.float64).reshape(-1),
        width=int(calib.width),
        height=int(calib.height),
        image_t_ns=tuple(int(t) for t in session.images.t_ns),
        # The user may re-place the anchor; the last reading is the final one.
        anchor_t_ns=int(session.anchor.t_ns[-1]),
        T_headset_anchor=np.asarray(session.anchor.T[-1], dtype=np.float64),
        head_t_ns=np.asarray(session.head_pose.t_ns, dtype=np.int64),
        head_poses=np.asarray(session.head_pose.T, dtype=np.float64),
        session=session,
    )


class _HeadPoses:
    """T_world_headset at arbitrary times (SLERP between samples), with a coverage check.

    Like :func:`motiontrans.geometry.interpolate_poses`, but with the rotations taken from the
    matrices without scipy's SVD (see :mod:`motiontrans.calibration.numerics`)."""

    def __init__(self, t_ns: np.ndarray, poses: FloatArray, max_gap_s: float) -> None:
        self.t_ns = t_ns
        self.poses = poses
        self.max_gap_ns = int(max_gap_s * 1e9)
        self._slerp: Slerp | None = None

    def covers(self, t_ns: int) -> bool:
        if len(self.t_ns) == 0:
            return False
        return int(self.t_ns[0]) - self.max_gap_ns <= t_ns <= int(self.t_ns[-1]) + self.max_gap_ns

    def at(self, t_ns: int) -> FloatArray:
        # Relative seconds keep float64 precision (absolute ns exceed 2**53).
        base = int(self.t_ns[0])
        times = (self.t_ns - base) / 1e9
        query = min(max((t_ns - base) / 1e9, float(times[0])), float(times[-1]))  # clamped to the ends
        out = np.eye(4)
        for axis in range(3):
            out[axis, 3] = np.interp(query, times, self.poses[:, axis, 3])
        if len(times) == 1:
            out[:3, :3] = Rotation.from_quat(quat_from_matrix(self.poses[0, :3, :3])).as_matrix()
        else:
            if self._slerp is None:
                self._slerp = Slerp(times, rotation_from_matrix(self.poses[:, :3, :3]))
            out[:3, :3] = self._slerp([query]).as_matrix()[0]
        return out


def calibrate(session_path: Path | str, config: CalibrationConfig = CalibrationConfig()) -> CalibrationResult:
    """Calibrate vr_to_camera (T_camera_headset) from one calibration session file.

    Raises :class:`SessionError` (naming the file and the session) when the session lacks what a
    calibration needs or the board is found in fewer than ``config.min_frames`` frames. A result
    that is computed but outside the configured limits comes back with ``passed`` False and the
    reasons in ``failures``.
    """
    path = Path(session_path)
    inputs = _load_inputs(path)
    try:
        return _calibrate(path, inputs, config)
    finally:
        inputs.session.close()


def _calibrate(path: Path, inputs: _Inputs, config: CalibrationConfig) -> CalibrationResult:
    def fail(problem: str, code: str) -> SessionError:
        return SessionError(path, problem, code=code, session_id=inputs.session_id)

    static_head = not config.use_head_pose
    head = _HeadPoses(inputs.head_t_ns, inputs.head_poses, config.max_head_pose_gap_s)
    if static_head:
        T_board_world = invert(inputs.T_headset_anchor)  # world := headset frame of the still head
    else:
        if not head.covers(inputs.anchor_t_ns):
            raise fail("no head pose near the anchor reading's time", "calibration_no_head_pose")
        T_board_world = invert(compose(head.at(inputs.anchor_t_ns), inputs.T_headset_anchor))

    detector = BoardDetector(inputs.board, inputs.K, inputs.D, min_corners=config.min_corners)
    n = len(inputs.image_t_ns)
    detections: list[FrameDetection] = []
    status: list[str] = []
    observations: dict[int, FrameObservation] = {}
    for i, t_ns in enumerate(inputs.image_t_ns):
        detection = detector.detect(inputs.session.images.decode(i))
        detections.append(detection)
        if not detection.ok:
            status.append(detection.reason)
            continue
        assert detection.T_board_camera is not None and detection.rms_px is not None
        if detection.rms_px > config.max_frame_reprojection_error_px:
            status.append(f"reprojection error {detection.rms_px:.3g} px above the frame limit")
            continue
        if not static_head and not head.covers(t_ns):
            status.append("no head pose at this time")
            continue
        T_board_headset = T_board_world if static_head else compose(T_board_world, head.at(t_ns))
        X = compose(invert(detection.T_board_camera), T_board_headset)
        observations[i] = FrameObservation(
            X, T_board_headset, detection.object_points, detection.image_points
        )
        status.append("used")

    found = len(observations)
    if found < config.min_frames:
        raise fail(
            f"ChArUco board usable in only {found} of {n} frames (min_frames {config.min_frames}); "
            f"frame problems: {_summarise(status)}",
            "calibration_too_few_frames",
        )

    # Outlier rejection around the robust centre, then the configured aggregation of the rest.
    centre = median_pose(np.stack([o.X for o in observations.values()]))
    for i, obs in list(observations.items()):
        dt_mm = 1e3 * norm(obs.X[:3, 3] - centre[:3, 3])
        dr_deg = float(np.degrees(rotation_distance_rad(obs.X[:3, :3], centre[:3, :3])))
        if dt_mm > config.outlier_translation_mm or dr_deg > config.outlier_rotation_deg:
            status[i] = f"outlier ({dt_mm:.3g} mm, {dr_deg:.3g} deg from the median)"
            del observations[i]
    if len(observations) < config.min_frames:
        raise fail(
            f"only {len(observations)} of {n} frames agree after outlier rejection "
            f"(min_frames {config.min_frames}); frame problems: {_summarise(status)}",
            "calibration_too_few_frames",
        )

    used = list(observations.values())
    X = AGGREGATORS.get(config.aggregation)(used, AggregationContext(inputs.K, inputs.D))
    X = _orthonormalise(X)

    X_used = np.stack([o.X for o in used])
    spread_mm = 1e3 * float(np.sqrt(np.mean(np.sum((X_used[:, :3, 3] - X[:3, 3]) ** 2, axis=1))))
    spread_deg = float(np.degrees(np.sqrt(np.mean(rotation_distance_rad(X_used[:, :3, :3], X[:3, :3]) ** 2))))
    frame_errors = tuple(d.rms_px for d in detections)
    mean_rms = float(np.mean([detections[i].rms_px for i in observations]))
    # Reprojection through the single calibrated X and the head-pose chain (informative only: an
    # anchor placement error shifts every frame alike, which the per-frame PnP errors cannot see).
    chain_rms = float(np.sqrt(np.mean([_chain_rms(o, X, inputs) ** 2 for o in used])))
    limits = {
        "max_reprojection_error_px": config.max_reprojection_error_px,
        "max_spread_mm": config.max_spread_mm,
        "max_spread_deg": config.max_spread_deg,
        "min_frames": float(config.min_frames),
    }
    failures = []
    if mean_rms > config.max_reprojection_error_px:
        failures.append(f"reprojection error {mean_rms:.3g} px > {config.max_reprojection_error_px:g} px")
    if spread_mm > config.max_spread_mm:
        failures.append(f"per-frame spread {spread_mm:.3g} mm > {config.max_spread_mm:g} mm")
    if spread_deg > config.max_spread_deg:
        failures.append(f"per-frame spread {spread_deg:.3g} deg > {config.max_spread_deg:g} deg")
    return CalibrationResult(
        session_id=inputs.session_id,
        source=path.name,
        vr_to_camera=X,
        K=inputs.K,
        D=inputs.D,
        width=inputs.width,
        height=inputs.height,
        reprojection_error_px=mean_rms,
        chain_reprojection_error_px=chain_rms,
        frame_t_ns=inputs.image_t_ns,
        frame_errors_px=frame_errors,
        frame_status=tuple(status),
        frames_used=len(used),
        frames_total=n,
        spread_mm=spread_mm,
        spread_deg=spread_deg,
        anchor_t_ns=inputs.anchor_t_ns,
        aggregation=config.aggregation,
        passed=not failures,
        failures=tuple(failures),
        limits=limits,
    )


def _chain_rms(obs: FrameObservation, X: FloatArray, inputs: _Inputs) -> float:
    T_camera_board = compose(X, invert(obs.T_board_headset))
    return reprojection_rms(obs.object_points, obs.image_points, T_camera_board, inputs.K, inputs.D)


def _orthonormalise(T: FloatArray) -> FloatArray:
    """Snap the rotation part to a rotation (averaging can leave it a hair off): through its unit
    quaternion, element-wise, not an SVD (LAPACK's bits depend on the CPU; see
    :mod:`motiontrans.calibration.numerics`). For a matrix ulps off orthogonal this is the nearest
    rotation to within those ulps."""
    out = np.array(T, dtype=np.float64, copy=True)
    out[:3, :3] = Rotation.from_quat(quat_from_matrix(T[:3, :3])).as_matrix()
    out[3] = [0.0, 0.0, 0.0, 1.0]
    return out


def _summarise(status: list[str]) -> str:
    counts: dict[str, int] = {}
    for s in status:
        if s != "used":
            counts[s] = counts.get(s, 0) + 1
    return ", ".join(f"{k} x{v}" for k, v in sorted(counts.items())) or "none"
