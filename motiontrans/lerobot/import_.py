"""A LeRobotDataset v3.0 of a Franka-like arm with a dexterous hand -> robot sessions (recording
format 1, one MCAP file an episode) that the normal DAG ingests like recorded ones.

What the dataset must carry, found by the ``names`` of its features (``ImportConfig`` holds them):

- the arm's 7 joint positions (rad), the flange pose in the robot base (position + xyzw
  quaternion) and the hand's 6 joints (Inspire hardware radians) in ``observation.state``;
- the commanded flange pose and hand joints (same names) in ``action``;
- one camera, an ``image`` or ``video`` feature, picked by its key (``--camera``);
- and, from outside the dataset because LeRobot has no place for them, the camera intrinsics and
  its pose in the robot base (``CameraInfo``, ``--camera-info FILE``).

Where the dataset lacks hand joints or an EE pose (or arm joints, or the action) the importer says
so in one line and refuses; it never invents them.

Our own export (``motiontrans.lerobot.export``, marked by ``meta/motiontrans.json``, layout 2 or
later, with ``franka_q``: layout 3 leaves it out unless ``include_franka_q``) is read the other way
round: its robot episodes become robot sessions again, its human episodes are left out (said in one
line). Arm joints: ``observation.joints.franka_q`` as they are;
camera extrinsics: each episode's ``T_base_camera`` from ``camera_calibration``; flange pose:
``T_base_camera @ T_camera_handbase @ inv(T_flange_handbase)`` from ``observation.state`` (the hand
base in the camera frame); hand joints: the state's model radians in hardware radians
(``motiontrans.robots.hand_units``); the commanded pose and hand joints likewise from ``action``
(the next frame's state). The intrinsics of the exported 224x224 frames are not in the export:
``--camera-info`` gives them (its ``T_base_camera`` is then unused: each episode has its own).

Two things are derived and say so in the session metadata: joint velocities (the recording
format has them; a finite difference of the positions over the timestamps) and JPEG images for
a ``video`` camera or PNG-encoded ``image`` frames (decoded and JPEG-encoded once).
JPEG ``image`` bytes are written as they are.
"""

from __future__ import annotations

import json
import logging
import re
from collections.abc import Iterator, Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from numpy.typing import NDArray

from motiontrans.dataset.poses import pose_from_state
from motiontrans.dataset.schema import HAND_SLICE, STATE_DIM, STATE_NAMES
from motiontrans.errors import SessionError
from motiontrans.geometry import pose_matrix
from motiontrans.lerobot import layout as L
from motiontrans.recording.schema import FRANKA_JOINTS, INSPIRE_JOINTS, SessionMeta
from motiontrans.recording.writer import SessionWriter
from motiontrans.robots.hand_units import hardware_rad_from_model_q
from motiontrans.robots.params import flange_from_hand_base

log = logging.getLogger(__name__)

EE_NAMES: tuple[str, ...] = ("ee.x", "ee.y", "ee.z", "ee.qx", "ee.qy", "ee.qz", "ee.qw")
START_NS = 1_000_000_000  # the imported sessions' clock starts here (LeRobot timestamps start at 0)
# What our own export calls its extra features (motiontrans.lerobot.export; not imported from there,
# which would pull the training loader and torch into the importer)
OWN_FRANKA_KEY = "observation.joints.franka_q"
OWN_MIN_LAYOUT_VERSION = 2
STOP_DELAY_NS = 1_000_000
_JPEG_SOI = b"\xff\xd8"


@dataclass(frozen=True)
class ImportConfig:
    """Which LeRobot features and names hold what (defaults: the names that
    docs/stages/export-lerobot.md documents)."""

    camera: str | None = None  # an image/video feature key; None: the dataset's only camera
    state_key: str = "observation.state"
    action_key: str = "action"
    arm_joint_names: tuple[str, ...] = FRANKA_JOINTS
    ee_names: tuple[str, ...] = EE_NAMES  # flange in the robot base: x, y, z (m), qx, qy, qz, qw
    hand_names: tuple[str, ...] = INSPIRE_JOINTS  # Inspire hardware radians, hardware order
    jpeg_quality: int = 95  # only for frames that are not JPEG already
    scene: str = "lerobot"
    operator: str = "lerobot"

    def __post_init__(self) -> None:
        if len(self.arm_joint_names) != len(FRANKA_JOINTS):
            raise ValueError(f"arm_joint_names: {len(FRANKA_JOINTS)} names needed")
        if len(self.ee_names) != len(EE_NAMES):
            raise ValueError("ee_names: x, y, z, qx, qy, qz, qw (7 names) needed")
        if len(self.hand_names) != len(INSPIRE_JOINTS):
            raise ValueError(f"hand_names: {len(INSPIRE_JOINTS)} names needed")
        if not 1 <= self.jpeg_quality <= 100:
            raise ValueError("jpeg_quality must be in 1..100")


@dataclass(frozen=True)
class CameraInfo:
    """The camera facts a LeRobot dataset has no place for: intrinsics and T_base_camera."""

    K: NDArray[np.float64]  # (3, 3)
    D: NDArray[np.float64]  # (5,) plumb_bob or (8,) rational_polynomial
    width: int
    height: int
    T_base_camera: NDArray[np.float64]  # (4, 4), OpenCV optical camera frame in the robot base

    @classmethod
    def from_json(cls, path: Path) -> CameraInfo:
        """``{"K": 3x3, "D": [5 or 8], "width": W, "height": H, "T_base_camera": 4x4}``."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
            return cls(
                np.asarray(data["K"], dtype=np.float64).reshape(3, 3),
                np.asarray(data["D"], dtype=np.float64).reshape(-1),
                int(data["width"]),
                int(data["height"]),
                np.asarray(data["T_base_camera"], dtype=np.float64).reshape(4, 4),
            )
        except FileNotFoundError:
            raise SessionError(path, "camera info file not found", code="lerobot.camera_info") from None
        except (KeyError, TypeError, ValueError) as exc:
            raise SessionError(
                path,
                f"not a camera info file (K, D, width, height, T_base_camera): {exc}",
                code="lerobot.camera_info",
            ) from None


@dataclass(frozen=True)
class ImportedSession:
    session_id: str
    path: Path
    episode_index: int
    task: str
    frames: int
    reencoded_images: int


# --- reading the dataset ---------------------------------------------------------------------------
def _fail(path: Path, problem: str, code: str = "lerobot.bad_input") -> SessionError:
    return SessionError(path, problem, code=code)


def read_info(root: Path) -> dict[str, Any]:
    """info.json, checked for the codebase version and the keys the importer uses."""
    path = Path(root) / L.INFO_PATH
    if not path.is_file():
        raise _fail(path, "missing meta file (not a LeRobot v3.0 dataset folder)", "lerobot.missing_meta")
    try:
        info = json.loads(path.read_text())
    except json.JSONDecodeError as exc:
        raise _fail(path, f"not JSON: {exc}") from None
    version = info.get("codebase_version") if isinstance(info, dict) else None
    if version != L.CODEBASE_VERSION:
        raise _fail(
            path,
            f"unsupported codebase version {version!r} (this importer reads {L.CODEBASE_VERSION}; "
            "LeRobot's convert_dataset_v21_to_v30 upgrades older datasets)",
            "lerobot.version",
        )
    for key in ("fps", "features", "data_path"):
        if key not in info:
            raise _fail(path, f"no {key!r}")
    for rel in (L.DEFAULT_TASKS_PATH, L.EPISODES_DIR):
        if not (Path(root) / rel).exists():
            raise _fail(Path(root) / rel, "missing meta file", "lerobot.missing_meta")
    return dict(info)


def feature_names(feature: Mapping[str, Any]) -> list[str]:
    """A feature's names as a flat list (v3.0 writes a list; some ported datasets a dict of lists)."""
    names = feature.get("names")
    if isinstance(names, Mapping):
        return [str(n) for group in names.values() for n in group]
    return [str(n) for n in names] if isinstance(names, list) else []


@dataclass(frozen=True)
class _Plan:
    """Where each recorded quantity sits: column indices into the state and action vectors."""

    state_width: int
    action_width: int
    arm: list[int]
    ee: list[int]
    hand: list[int]
    action_ee: list[int]
    action_hand: list[int]
    camera: str
    camera_dtype: str
    own: _OwnExport | None = None  # set for our own export: its robot episodes' extrinsics


@dataclass(frozen=True)
class _OwnExport:
    """What our own export adds for its robot episodes: episode index -> T_base_camera."""

    T_base_camera: dict[int, NDArray[np.float64]]


def _indices(names: Sequence[str], wanted: Sequence[str]) -> list[int] | None:
    index = {n: i for i, n in enumerate(names)}
    return [index[w] for w in wanted] if all(w in index for w in wanted) else None


def _vector_feature(info_path: Path, features: Mapping[str, Any], key: str) -> tuple[int, list[str]]:
    feature = features.get(key)
    if not isinstance(feature, Mapping):
        raise _fail(info_path, f"no {key!r} feature", "lerobot.missing_feature")
    shape, names = list(feature.get("shape", [])), feature_names(feature)
    if len(shape) != 1 or (names and len(names) != shape[0]):
        raise _fail(
            info_path,
            f"feature shape mismatch: {key} has shape {shape} but {len(names)} names",
            "lerobot.shape",
        )
    return int(shape[0]), names


def _camera_key(info_path: Path, features: Mapping[str, Any], config: ImportConfig) -> str:
    cameras = [k for k, f in features.items() if f.get("dtype") in (L.IMAGE_DTYPE, L.VIDEO_DTYPE)]
    camera = config.camera
    if camera is None:
        if len(cameras) != 1:
            raise _fail(info_path, f"{len(cameras)} cameras ({', '.join(cameras)}): pick one with --camera")
        camera = cameras[0]
    elif camera not in cameras:
        raise _fail(info_path, f"no camera {camera!r} (cameras: {', '.join(cameras) or 'none'})")
    return camera


def _own_plan(root: Path, info: Mapping[str, Any], config: ImportConfig) -> _Plan:
    """Our own export: 15-d states and actions, franka_q, per-episode T_base_camera."""
    info_path, meta_path = Path(root) / L.INFO_PATH, Path(root) / L.MOTIONTRANS_META_PATH
    try:
        meta = json.loads(meta_path.read_text())
        version = int(meta.get("layout_version", 0))
        calibration = meta.get("camera_calibration", {}).get("T_base_camera", {})
        extrinsics = {int(e): np.asarray(T, dtype=np.float64).reshape(4, 4) for e, T in calibration.items()}
    except (json.JSONDecodeError, AttributeError, TypeError, ValueError) as exc:
        raise _fail(meta_path, f"not a motiontrans export meta file: {exc}") from None
    if version < OWN_MIN_LAYOUT_VERSION:
        raise _fail(
            meta_path,
            f"a motiontrans export of layout {version} (no arm joints, no camera calibration): "
            "export the shards again (layout 2 or later) or import the original sessions",
            "lerobot.own_export",
        )
    features = info["features"]
    for key in (config.state_key, config.action_key):
        width, names = _vector_feature(info_path, features, key)
        if width != STATE_DIM or (names and names != list(STATE_NAMES)):
            raise _fail(
                info_path, f"feature shape mismatch: {key} is not the 15-d motiontrans state", "lerobot.shape"
            )
    if OWN_FRANKA_KEY not in features:  # layout 3: franka_q is left out unless asked for
        raise _fail(
            info_path,
            f"a motiontrans export without {OWN_FRANKA_KEY} (no arm joints): export again with "
            "export_lerobot.include_franka_q: true",
            "lerobot.own_export",
        )
    arm_width, _ = _vector_feature(info_path, features, OWN_FRANKA_KEY)
    if arm_width != len(FRANKA_JOINTS):
        raise _fail(
            info_path, f"feature shape mismatch: {OWN_FRANKA_KEY} has {arm_width} values", "lerobot.shape"
        )
    camera = _camera_key(info_path, features, config)
    return _Plan(
        STATE_DIM, STATE_DIM, [], [], [], [], [], camera, features[camera]["dtype"], _OwnExport(extrinsics)
    )


def plan(root: Path, info: Mapping[str, Any], config: ImportConfig) -> _Plan:
    info_path = Path(root) / L.INFO_PATH
    if (Path(root) / L.MOTIONTRANS_META_PATH).is_file():
        return _own_plan(root, info, config)
    features = info["features"]
    width, names = _vector_feature(info_path, features, config.state_key)
    found = {
        what: _indices(names, wanted)
        for what, wanted in (
            ("hand joints", config.hand_names),
            ("EE pose", config.ee_names),
            ("arm joints", config.arm_joint_names),
        )
    }
    for what, idx in found.items():
        if idx is None:
            wanted = {"hand joints": config.hand_names, "EE pose": config.ee_names}.get(
                what, config.arm_joint_names
            )
            raise _fail(
                info_path,
                f"no {what} in {config.state_key} (names {', '.join(wanted)}); refusing, nothing is invented",
                "lerobot.missing_feature",
            )
    action_width, action_names = _vector_feature(info_path, features, config.action_key)
    action_ee, action_hand = (
        _indices(action_names, config.ee_names),
        _indices(action_names, config.hand_names),
    )
    if action_ee is None or action_hand is None:
        raise _fail(
            info_path,
            f"no commanded EE pose and hand joints in {config.action_key} (names "
            f"{', '.join((*config.ee_names, *config.hand_names))})",
            "lerobot.missing_feature",
        )
    camera = _camera_key(info_path, features, config)
    arm, ee, hand = found["arm joints"], found["EE pose"], found["hand joints"]
    assert arm is not None and ee is not None and hand is not None  # checked above
    return _Plan(
        width, action_width, arm, ee, hand, action_ee, action_hand, camera, features[camera]["dtype"]
    )


def _data_files(root: Path) -> list[Path]:
    files = sorted(Path(root).glob(f"{L.DATA_DIR}/chunk-*/file-*.parquet"))
    if not files:
        raise _fail(
            Path(root) / L.DATA_DIR, "no data files (data/chunk-XXX/file-XXX.parquet)", "lerobot.missing_data"
        )
    return files


def _matrix(table: pa.Table, key: str, width: int, path: Path) -> NDArray[np.float64]:
    """A vector column as (N, width) float64, refusing any other width."""
    if key not in table.column_names:
        raise _fail(path, f"no column {key!r}", "lerobot.missing_feature")
    column = table.column(key).combine_chunks()
    if not (
        pa.types.is_list(column.type)
        or pa.types.is_fixed_size_list(column.type)
        or pa.types.is_large_list(column.type)
    ):
        raise _fail(path, f"feature shape mismatch: {key} is {column.type}, not a vector", "lerobot.shape")
    lengths = _list_lengths(column)
    if len(lengths) and (lengths.min() != width or lengths.max() != width):
        raise _fail(
            path,
            f"feature shape mismatch: {key} has {int(lengths.min())}..{int(lengths.max())} values per frame, "
            f"info.json declares [{width}]",
            "lerobot.shape",
        )
    return np.asarray(column.flatten().to_numpy(zero_copy_only=False), dtype=np.float64).reshape(-1, width)


def _list_lengths(column: pa.Array) -> NDArray[np.int64]:
    if pa.types.is_fixed_size_list(column.type):
        return np.full(len(column), column.type.list_size, dtype=np.int64)
    offsets = np.asarray(column.offsets.to_numpy(), dtype=np.int64)
    return np.diff(offsets)


def _tasks(root: Path) -> dict[int, str]:
    path = Path(root) / L.DEFAULT_TASKS_PATH
    table = pq.read_table(path)
    # pandas writes the "task" index as a column (named "task", or __index_level_0__ unnamed)
    name = next((n for n in ("task", "__index_level_0__") if n in table.column_names), None)
    if name is None or "task_index" not in table.column_names:
        raise _fail(path, "no task / task_index columns")
    return {
        int(i): str(t)
        for i, t in zip(table.column("task_index").to_pylist(), table.column(name).to_pylist(), strict=True)
    }


def _episode_rows(root: Path) -> dict[int, dict[str, Any]]:
    rows: dict[int, dict[str, Any]] = {}
    for path in sorted((Path(root) / L.EPISODES_DIR).glob("chunk-*/file-*.parquet")):
        table = pq.read_table(path)
        keep = [c for c in table.column_names if not c.startswith(L.STATS_PREFIX + "/")]
        for row in table.select(keep).to_pylist():
            rows[int(row["episode_index"])] = row
    return rows


# --- images ----------------------------------------------------------------------------------------
def _as_jpeg(data: bytes, quality: int) -> tuple[bytes, bool]:
    """JPEG bytes as they are; anything else (PNG) decoded and JPEG-encoded once (True)."""
    if data[:2] == _JPEG_SOI:
        return data, False
    image = cv2.imdecode(np.frombuffer(data, dtype=np.uint8), cv2.IMREAD_COLOR)
    if image is None:
        raise ValueError("image bytes do not decode")
    return _encode(image, quality), True


def _encode(bgr: NDArray[Any], quality: int) -> bytes:
    ok, buf = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, quality])
    if not ok:
        raise ValueError("JPEG encoding failed")
    return buf.tobytes()


def _video_frames(path: Path, start_s: float, n: int, fps: float, quality: int) -> list[bytes]:
    """``n`` frames from ``start_s`` on (LeRobot's videos/<key>/from_timestamp), as JPEG."""
    import av

    if not path.is_file():
        raise _fail(path, "video file missing", "lerobot.missing_data")
    out: list[bytes] = []
    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        for frame in container.decode(stream):
            if frame.time is None or frame.time < start_s - 0.5 / fps:
                continue
            out.append(_encode(frame.to_ndarray(format="bgr24"), quality))
            if len(out) == n:
                break
    if len(out) != n:
        raise _fail(
            path, f"{len(out)} video frames from {start_s:.3f} s, expected {n}", "lerobot.missing_data"
        )
    return out


def _episode_jpegs(
    root: Path,
    info: Mapping[str, Any],
    p: _Plan,
    table: pa.Table,
    episode: Mapping[str, Any],
    config: ImportConfig,
) -> tuple[list[bytes], int]:
    if p.camera_dtype == L.IMAGE_DTYPE:
        out, redone = [], 0
        for value in table.column(p.camera).to_pylist():
            jpeg, again = _as_jpeg(bytes(value["bytes"]), config.jpeg_quality)
            out.append(jpeg)
            redone += again
        return out, redone
    key = p.camera
    rel = str(info["video_path"]).format(
        video_key=key,
        chunk_index=int(episode[f"videos/{key}/chunk_index"]),
        file_index=int(episode[f"videos/{key}/file_index"]),
    )
    frames = _video_frames(
        Path(root) / rel,
        float(episode[f"videos/{key}/from_timestamp"]),
        table.num_rows,
        float(info["fps"]),
        config.jpeg_quality,
    )
    return frames, len(frames)


# --- sessions ---------------------------------------------------------------------------------------
def task_name(prompt: str) -> str:
    """A snake_case task name for a LeRobot task (a prompt): lower case, runs of other characters
    -> "_", at most 60 characters; "task" if nothing is left."""
    slug = re.sub(r"[^a-z0-9]+", "_", prompt.lower()).strip("_")[:60].strip("_")
    if not slug or not slug[0].isalpha():
        slug = f"task_{slug}".strip("_")
    return slug


def _rigid(position: NDArray[np.float64], quat: NDArray[np.float64]) -> NDArray[np.float64]:
    # float32 datasets carry quaternions a few 1e-8 off unit norm: normalise before building poses
    quat = quat / np.linalg.norm(quat, axis=-1, keepdims=True)
    return pose_matrix(position, quat)


def _frames_by_episode(root: Path, p: _Plan) -> Iterator[tuple[int, pa.Table, Path]]:
    for path in _data_files(root):
        table = pq.read_table(path)
        for column in ("episode_index", "index", "timestamp"):
            if column not in table.column_names:
                raise _fail(path, f"no column {column!r}", "lerobot.missing_feature")
        if p.camera_dtype == L.IMAGE_DTYPE and p.camera not in table.column_names:
            raise _fail(path, f"no column {p.camera!r}", "lerobot.missing_feature")
        episodes = np.asarray(table.column("episode_index").to_numpy(), dtype=np.int64)
        for e in np.unique(episodes):
            yield int(e), table.filter(pa.array(episodes == e)).sort_by("index"), path


def _write_session(
    out: Path,
    session_id: str,
    meta: SessionMeta,
    camera: CameraInfo,
    t_ns: NDArray[np.int64],
    values: dict[str, NDArray[np.float64]],
    jpegs: Sequence[bytes],
) -> Path:
    path = out / f"{session_id}.mcap"
    with SessionWriter(path, meta) as writer:
        t0 = int(t_ns[0])
        writer.write_event(t0, "recording_start")
        writer.write_camera_calibration(t0, camera.K, camera.D, camera.width, camera.height)
        writer.write_camera_extrinsic(t0, camera.T_base_camera)
        T_ee, T_cmd = values["T_ee"], values["T_cmd"]
        for i, t in enumerate(int(v) for v in t_ns):
            writer.write_franka_state(t, values["q"][i], values["dq"][i], T_ee[i])
            writer.write_hand_joints(t, values["hand"][i])
            writer.write_action(t, T_cmd[i], values["hand_cmd"][i])
            writer.write_image(t, jpegs[i])
        writer.write_event(int(t_ns[-1]) + STOP_DELAY_NS, "recording_stop")
    return path


def import_lerobot(
    root: Path | str, out_dir: Path | str, camera: CameraInfo | None, config: ImportConfig = ImportConfig()
) -> list[ImportedSession]:
    """One robot session file per episode of the dataset at ``root``, into ``out_dir``."""
    root, out = Path(root), Path(out_dir)
    info = read_info(root)
    p = plan(root, info, config)
    if camera is None:
        raise _fail(
            root / L.INFO_PATH,
            "no camera calibration (LeRobot datasets carry no intrinsics or T_base_camera; a "
            "motiontrans export carries T_base_camera but no intrinsics): pass --camera-info FILE",
            "lerobot.camera_info",
        )
    tasks, episodes = _tasks(root), _episode_rows(root)
    robot = str(info.get("robot_type") or "unknown")
    results = []
    left_out: list[int] = []
    for e, table, path in _frames_by_episode(root, p):
        if table.num_rows < 2:
            raise _fail(path, f"episode {e} has {table.num_rows} frame(s); a session needs 2 or more")
        if e not in episodes:
            raise _fail(root / L.EPISODES_DIR, f"episode {e} is in {path.name} but not in the episodes table")
        if p.own is not None and e not in p.own.T_base_camera:
            left_out.append(e)  # a human episode of our own export: no arm, nothing to record
            continue
        state = _matrix(table, config.state_key, p.state_width, path)
        action = _matrix(table, config.action_key, p.action_width, path)
        t = _episode_times(table, info, p)
        t_ns = START_NS + np.round(t * 1e9).astype(np.int64)
        if np.any(np.diff(t_ns) <= 0):
            raise _fail(path, f"episode {e}: timestamps do not increase")
        prompt = (
            tasks.get(int(table.column("task_index")[0].as_py()), "")
            if "task_index" in table.column_names
            else ""
        )
        prompt = prompt or str((episodes[e].get("tasks") or [""])[0])
        episode_camera = camera
        if p.own is not None:
            T_bc = p.own.T_base_camera[e]
            values = _own_values(
                state, action, _matrix(table, OWN_FRANKA_KEY, len(FRANKA_JOINTS), path), T_bc
            )
            episode_camera = replace(camera, T_base_camera=T_bc)
        else:
            q = state[:, p.arm]
            values = {
                "q": q,
                "T_ee": _rigid(state[:, p.ee[:3]], state[:, p.ee[3:]]),
                "hand": state[:, p.hand],
                "T_cmd": _rigid(action[:, p.action_ee[:3]], action[:, p.action_ee[3:]]),
                "hand_cmd": action[:, p.action_hand],
            }
        values["dq"] = np.gradient(values["q"], t, axis=0)
        jpegs, redone = _episode_jpegs(root, info, p, table, episodes[e], config)
        session_id = f"{task_name(root.name)}-e{e:06d}"
        meta = SessionMeta(
            session_id=session_id,
            session_kind="robot",
            task_name=task_name(prompt),
            task_prompt=prompt,
            scene=config.scene,
            operator=config.operator,
            camera_serial=f"lerobot:{p.camera}",
            robot_serial=f"lerobot:{robot}",
            hand_serial=f"lerobot:{robot}",
            extra={
                "source": "lerobot",
                "lerobot_dataset": root.name,
                "lerobot_codebase_version": str(info["codebase_version"]),
                "lerobot_episode_index": str(e),
                "franka_velocity": "finite difference of the joint positions (numpy.gradient)",
                "images": f"{redone} of {len(jpegs)} JPEG-encoded on import"
                if redone
                else "JPEG bytes as recorded",
                **(_own_extra(episodes[e]) if p.own is not None else {}),
            },
        )
        try:
            written = _write_session(out, session_id, meta, episode_camera, t_ns, values, jpegs)
        except ValueError as exc:  # the writer's checks: non-rigid poses, NaN, bad images
            raise _fail(path, f"episode {e}: {exc}") from None
        results.append(ImportedSession(session_id, written, e, prompt, len(t_ns), redone))
        log.info("episode %d -> %s (%d frames)", e, written, len(t_ns))
    if left_out:
        log.info("%d human episode(s) of a motiontrans export left out (no arm to record)", len(left_out))
    return results


def _episode_times(table: pa.Table, info: Mapping[str, Any], p: _Plan) -> NDArray[np.float64]:
    """Seconds from the episode start. LeRobot stores float32 timestamps; our own export's are
    frame_index / fps rounded to float32, so for it the exact frame_index / fps is used (the
    imported session then lies on the policy grid again, and prepare samples it at its knots)."""
    if p.own is not None and "frame_index" in table.column_names:
        return np.asarray(table.column("frame_index").to_numpy(), dtype=np.float64) / float(info["fps"])
    return np.asarray(table.column("timestamp").to_numpy(), dtype=np.float64)


def _own_values(
    state: NDArray[np.float64], action: NDArray[np.float64], q: NDArray[np.float64], T_bc: NDArray[np.float64]
) -> dict[str, NDArray[np.float64]]:
    """A robot episode of our own export as the recording format's quantities (module docstring)."""
    if not np.isfinite(q).all():
        raise ValueError("franka_q is not finite on a robot episode")

    def flange(states: NDArray[np.float64]) -> NDArray[np.float64]:
        return flange_from_hand_base(T_bc @ pose_from_state(states))

    return {
        "q": q,
        "T_ee": flange(state),
        "hand": hardware_rad_from_model_q(state[:, HAND_SLICE]),
        "T_cmd": flange(action),
        "hand_cmd": hardware_rad_from_model_q(action[:, HAND_SLICE]),
    }


def _own_extra(episode: Mapping[str, Any]) -> dict[str, str]:
    return {
        "motiontrans_session_id": str(episode.get("session_id", "")),
        "franka_ee": "flange from observation.state (hand base in the camera) and T_base_camera",
        "inspire_joints": "observation.state's model radians in hardware radians (hand_units)",
    }
