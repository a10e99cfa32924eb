"""Simulated VR -> camera calibration sessions (paper appendix "Calibration between VR Headset and
RGB Camera").

A ChArUco board lies on a table; the seated user looks at it (keeping the head nearly still) while
the ZED on the headset takes a few images; then the user places the virtual anchor block on the
board origin and the headset reports the anchor's pose in its own frame. The session file holds
what a real one holds (board record, intrinsics, JPEG images, head poses, the anchor reading), and
a ``<path>.truth.json`` sidecar holds the ground truth for tests and reports.

Rendering is a small MuJoCo scene of its own: a table box and the board as a textured plane whose
texture is OpenCV's own ``generateImage`` output. MuJoCo maps a plane's 2D texture with the image's
top-left at the plane's local (-x, +y) corner, so the board frame (x right, y down the image, z into
the board) sits in the plane's frame at (-w/2, +h/2) with axes (+x, -y, -z); tests check this by
projecting the board corners through the true pose and comparing with detections.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from motiontrans.calibration.board import board_image, board_size_m
from motiontrans.geometry import FloatArray, invert
from motiontrans.io import write_json_atomic
from motiontrans.recording import ChArUcoBoard, SessionKind, SessionMeta, SessionWriter
from motiontrans.sim.camera import CameraIntrinsics, opencv_pose_to_mujoco
from motiontrans.sim.headset import (
    CALIBRATION_HEAD_MOTION,
    DEFAULT_TABLE_CENTER,
    T_SIM_VR,
    HeadMotionConfig,
    head_motion,
    sample_mount,
    sample_viewpoint,
)

# 7 x 5 squares of 5 cm (35 x 25 cm, fits A3), 3.7 cm 4x4 markers: large enough to be found in
# small test images; an odd row count avoids OpenCV's legacy-pattern ambiguity.
DEFAULT_BOARD = ChArUcoBoard(
    dictionary="DICT_4X4_50", squares_x=7, squares_y=5, square_length_m=0.05, marker_length_m=0.037
)
# Standard deviation (per in-plane axis) of where the user drops the anchor block relative to the
# board origin; the headset's depth-based table fit fixes the height.
DEFAULT_ANCHOR_NOISE_MM = 3.0
# Device clock at the session start (any fixed value; files carry absolute device timestamps).
DEFAULT_START_NS = 1_700_000_000_000_000_000
TRUTH_SUFFIX = ".truth.json"

# Board-frame pose in the board plane geom's frame (see the module docstring).
_BOARD_AXES_IN_PLANE = np.diag([1.0, -1.0, -1.0])
_TABLE_SIZE_M = (0.8, 1.2, 0.03)  # sim x (depth, away from the user), sim y (width), thickness
_BOARD_LIFT_M = 0.0005  # board surface above the table top (no z-fighting)
_TABLE_HEIGHT_M = 0.75  # floor below the table top


def truth_path(session_path: Path | str) -> Path:
    """The ground-truth sidecar of a simulated session: ``<session_path>.truth.json``."""
    return Path(f"{session_path}{TRUTH_SUFFIX}")


@dataclass(frozen=True)
class BoardPlacement:
    """Where the board lands on the table around ``table_center`` (uniform ranges)."""

    offset_m: float = 0.03  # +- in the table plane
    yaw_deg: float = 8.0  # +- about the table normal


def board_pose_on_table(
    spec: ChArUcoBoard, table_center: ArrayLike, yaw_rad: float = 0.0, offset_xz: ArrayLike = (0.0, 0.0)
) -> FloatArray:
    """T_world_board (vr_world) for a board lying face up on the table, centred near ``table_center``.

    Facing the seated user (who looks along -z), board x points to the user's right (+x) and board
    y towards the user (+z), so board z = x cross y points down into the table.
    """
    center = np.asarray(table_center, dtype=np.float64)
    R_flat = np.stack([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0], [0.0, -1.0, 0.0]], axis=1)
    R = Rotation.from_rotvec([0.0, yaw_rad, 0.0]).as_matrix() @ R_flat
    width, height = board_size_m(spec)
    offset = np.asarray(offset_xz, dtype=np.float64)
    board_center = center + np.array([offset[0], _BOARD_LIFT_M, offset[1]])
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = board_center - R @ np.array([width / 2.0, height / 2.0, 0.0])
    return T


def sample_board_pose(
    rng: np.random.Generator,
    spec: ChArUcoBoard,
    table_center: ArrayLike,
    placement: BoardPlacement = BoardPlacement(),
) -> FloatArray:
    yaw = math.radians(rng.uniform(-placement.yaw_deg, placement.yaw_deg))
    offset = rng.uniform(-placement.offset_m, placement.offset_m, size=2)
    return board_pose_on_table(spec, table_center, yaw, offset)


def _fmt(values: ArrayLike) -> str:
    return " ".join(f"{float(v):.9g}" for v in np.asarray(values, dtype=np.float64).reshape(-1))


def _mj_quat(R: FloatArray) -> FloatArray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


class CalibrationScene:
    """Table + board MuJoCo scene rendering the ZED view for a camera pose in vr_world."""

    def __init__(
        self,
        spec: ChArUcoBoard,
        T_world_board: ArrayLike,
        intrinsics: CameraIntrinsics,
        *,
        px_per_square: int = 120,
        margin_squares: float = 0.5,
    ) -> None:
        # Headless rendering by default; MUJOCO_GL must be set before mujoco's first import.
        os.environ.setdefault("MUJOCO_GL", "egl")
        os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
        import mujoco

        self._mujoco = mujoco
        self.intrinsics = intrinsics
        margin_px = round(margin_squares * px_per_square)
        texture = board_image(spec, px_per_square, margin_px)
        ok, png = cv2.imencode(".png", texture)
        if not ok:
            raise RuntimeError("could not encode the board texture")
        width, height = board_size_m(spec)
        margin_m = margin_px / px_per_square * spec.square_length_m
        # Board frame in the plane geom's frame: the chessboard's top-left corner is at (-w/2, +h/2).
        T_plane_board = np.eye(4)
        T_plane_board[:3, :3] = _BOARD_AXES_IN_PLANE
        T_plane_board[:3, 3] = [-width / 2.0, height / 2.0, 0.0]
        T_sim_plane = T_SIM_VR @ np.asarray(T_world_board, dtype=np.float64) @ invert(T_plane_board)
        table_top = T_sim_plane[:3, 3] - np.array([0.0, 0.0, _BOARD_LIFT_M])
        tx, ty, tz = _TABLE_SIZE_M
        cam_attrs = " ".join(f'{k}="{v}"' for k, v in intrinsics.mjcf_attributes().items())
        xml = f"""
<mujoco model="calibration_table">
  <visual>
    <global offwidth="{intrinsics.width}" offheight="{intrinsics.height}"/>
    <quality shadowsize="0"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.35 0.35 0.35" specular="0 0 0"/>
  </visual>
  <asset>
    <texture name="board" type="2d" file="board.png"/>
    <material name="board" texture="board" texrepeat="1 1" texuniform="false" specular="0" shininess="0"/>
    <material name="table" rgba="0.55 0.42 0.3 1" specular="0.05"/>
    <material name="floor" rgba="0.3 0.3 0.32 1" specular="0"/>
  </asset>
  <worldbody>
    <light directional="true" pos="0 0 3" dir="0.2 0.3 -1" diffuse="0.55 0.55 0.55" castshadow="false"/>
    <geom name="floor" type="plane" pos="{_fmt(table_top - [0.0, 0.0, _TABLE_HEIGHT_M])}" size="3 3 0.1"
          material="floor"/>
    <geom name="table" type="box" pos="{_fmt(table_top - [0.0, 0.0, tz / 2.0])}"
          size="{_fmt([tx / 2.0, ty / 2.0, tz / 2.0])}" material="table"/>
    <geom name="board" type="plane" pos="{_fmt(T_sim_plane[:3, 3])}"
          quat="{_fmt(_mj_quat(T_sim_plane[:3, :3]))}"
          size="{_fmt([width / 2.0 + margin_m, height / 2.0 + margin_m, 0.01])}" material="board"/>
    <camera name="zed_left" pos="0 0 1" {cam_attrs}/>
  </worldbody>
</mujoco>
"""
        self.model = mujoco.MjModel.from_xml_string(xml, assets={"board.png": png.tobytes()})
        self.data = mujoco.MjData(self.model)
        self._camera_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_CAMERA, "zed_left")
        self._renderer = mujoco.Renderer(self.model, intrinsics.height, intrinsics.width)

    def render(self, T_world_camera: ArrayLike) -> np.ndarray:
        """RGB image (H, W, 3) uint8 of the OpenCV camera at ``T_world_camera`` (vr_world)."""
        T_sim_camera_mj = opencv_pose_to_mujoco(T_SIM_VR @ np.asarray(T_world_camera, dtype=np.float64))
        self.model.cam_pos[self._camera_id] = T_sim_camera_mj[:3, 3]
        self.model.cam_quat[self._camera_id] = _mj_quat(T_sim_camera_mj[:3, :3])
        self._mujoco.mj_forward(self.model, self.data)
        self._renderer.update_scene(self.data, camera=self._camera_id)
        return np.array(self._renderer.render(), copy=True)

    def close(self) -> None:
        self._renderer.close()

    def __enter__(self) -> CalibrationScene:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


@dataclass(frozen=True)
class CalibrationTruth:
    """Ground truth of one simulated calibration session (also written as the sidecar JSON)."""

    session_id: str
    vr_to_camera: FloatArray  # T_camera_headset
    T_headset_camera: FloatArray
    T_world_board: FloatArray
    T_world_headset: FloatArray  # nominal head pose (before in-session head motion)
    T_world_headset_anchor: FloatArray  # head pose when the anchor was read
    T_board_anchor: FloatArray  # the anchor's true placement on the board (noise)
    anchor_noise_mm: float
    image_t_ns: tuple[int, ...]
    anchor_t_ns: int
    intrinsics: CameraIntrinsics
    extra: dict[str, Any] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        def m(T: FloatArray) -> list[list[float]]:
            return [[float(v) for v in row] for row in np.asarray(T)]

        return {
            "session_id": self.session_id,
            "vr_to_camera": m(self.vr_to_camera),
            "T_headset_camera": m(self.T_headset_camera),
            "T_world_board": m(self.T_world_board),
            "T_world_headset": m(self.T_world_headset),
            "T_world_headset_anchor": m(self.T_world_headset_anchor),
            "T_board_anchor": m(self.T_board_anchor),
            "anchor_noise_mm": float(self.anchor_noise_mm),
            "anchor_offset_mm": [float(v) * 1e3 for v in self.T_board_anchor[:3, 3]],
            "image_t_ns": list(self.image_t_ns),
            "anchor_t_ns": int(self.anchor_t_ns),
            "intrinsics": {
                "width": self.intrinsics.width,
                "height": self.intrinsics.height,
                "K": m(self.intrinsics.K),
            },
            **self.extra,
        }


def _child_rngs(seed: int | None, rng: np.random.Generator | None, n: int) -> list[np.random.Generator]:
    """Independent streams per random quantity, so fixing one input never shifts the others."""
    base = int(rng.integers(0, 2**63)) if rng is not None else int(seed or 0)
    return [np.random.default_rng(s) for s in np.random.SeedSequence(base).spawn(n)]


def record_calibration_session(
    path: Path | str,
    *,
    session_id: str,
    T_headset_camera: ArrayLike | None = None,
    T_world_headset: ArrayLike | None = None,
    T_world_board: ArrayLike | None = None,
    intrinsics: CameraIntrinsics | None = None,
    anchor_noise_mm: float = DEFAULT_ANCHOR_NOISE_MM,
    anchor_yaw_noise_deg: float = 0.0,
    anchor_height_noise_mm: float = 0.0,
    seed: int | None = 0,
    rng: np.random.Generator | None = None,
    n_frames: int = 10,
    frame_interval_s: float = 0.2,
    head_motion_config: HeadMotionConfig = CALIBRATION_HEAD_MOTION,
    board: ChArUcoBoard = DEFAULT_BOARD,
    table_center: ArrayLike = DEFAULT_TABLE_CENTER,
    placement: BoardPlacement = BoardPlacement(),
    scene: str = "calibration_table",
    camera_serial: str = "SIM-ZED2-0001",
    headset_serial: str = "SIM-QUEST3-0001",
    headset_hz: float = 30.0,
    jpeg_quality: int = 95,
    pixel_noise_std: float = 1.5,
    start_ns: int = DEFAULT_START_NS,
) -> CalibrationTruth:
    """Render and write one calibration session MCAP at ``path`` and its ``.truth.json`` sidecar.

    Unset poses are drawn: the mount by :func:`sample_mount`, the head by :func:`sample_viewpoint`
    looking at the board, the board by :func:`sample_board_pose`. ``rng`` (if given) replaces
    ``seed``. The head moves slightly (``head_motion_config``) while ``n_frames`` images are taken
    every ``frame_interval_s``; then the anchor is read once, with the head pose at that moment.
    ``anchor_noise_mm`` is the per-axis standard deviation of the anchor's placement in the board
    plane (0 allowed); ``anchor_yaw_noise_deg`` / ``anchor_height_noise_mm`` add a yaw error and a
    table-height error (both 0 by default: the headset snaps the anchor to the fitted table plane).
    The same arguments give byte-identical files.
    """
    if n_frames < 1:
        raise ValueError(f"n_frames must be >= 1 (a calibration session has images), got {n_frames}")
    if min(anchor_noise_mm, anchor_yaw_noise_deg, anchor_height_noise_mm) < 0:
        raise ValueError("anchor noise must be >= 0")
    rng_mount, rng_view, rng_board, rng_motion, rng_anchor, rng_pixels = _child_rngs(seed, rng, 6)
    intrinsics = intrinsics or CameraIntrinsics.zed2_like(1280, 720)
    T_hc = sample_mount(rng_mount) if T_headset_camera is None else np.asarray(T_headset_camera, np.float64)
    T_wb = (
        sample_board_pose(rng_board, board, table_center, placement)
        if T_world_board is None
        else np.asarray(T_world_board, np.float64)
    )
    if T_world_headset is None:
        width, height = board_size_m(board)
        board_center = T_wb[:3, :3] @ np.array([width / 2.0, height / 2.0, 0.0]) + T_wb[:3, 3]
        T_wh = sample_viewpoint(rng_view, board_center)
    else:
        T_wh = np.asarray(T_world_headset, np.float64)

    # Timeline (device ns): head poses at headset_hz over the whole session plus one at the anchor
    # reading's instant (the format pairs the anchor with the head pose of the same timestamp);
    # images off the head-pose grid, then the anchor reading.
    def to_ns(seconds: float) -> int:
        return int(start_ns + round(float(seconds) * 1e9))

    image_ns = [to_ns(0.5 + frame_interval_s * i + 0.0037) for i in range(n_frames)]
    anchor_ns = to_ns(0.5 + frame_interval_s * n_frames + 1.0)
    end_ns = anchor_ns + 500_000_000
    grid_ns = [to_ns(k / headset_hz) for k in range(int((end_ns - start_ns) * 1e-9 * headset_hz) + 1)]
    head_ns = sorted({*grid_ns, anchor_ns})
    motion_ns = np.array([*head_ns, *image_ns], dtype=np.int64)
    T_wh_t = T_wh @ head_motion(rng_motion, (motion_ns - start_ns) / 1e9, head_motion_config)
    T_wh_head = T_wh_t[: len(head_ns)]
    T_wh_images = T_wh_t[len(head_ns) :]
    T_wh_anchor = T_wh_head[head_ns.index(anchor_ns)]

    # The anchor lands near the board origin: in-plane offset; the height is snapped to the table
    # (exactly, unless a depth-fit error is asked for); optional yaw error about the table normal.
    offset = rng_anchor.normal(0.0, anchor_noise_mm * 1e-3, size=2)
    height = rng_anchor.normal(0.0, anchor_height_noise_mm * 1e-3) if anchor_height_noise_mm > 0 else 0.0
    yaw = math.radians(rng_anchor.normal(0.0, anchor_yaw_noise_deg)) if anchor_yaw_noise_deg > 0 else 0.0
    T_board_anchor = np.eye(4)
    T_board_anchor[:3, :3] = Rotation.from_rotvec([0.0, 0.0, yaw]).as_matrix()
    T_board_anchor[:3, 3] = [offset[0], offset[1], height]
    T_headset_anchor = invert(T_wh_anchor) @ T_wb @ T_board_anchor

    meta = SessionMeta(
        session_id=session_id,
        session_kind=SessionKind.CALIBRATION.value,
        scene=scene,
        operator="simulator",
        camera_serial=camera_serial,
        headset_serial=headset_serial,
    )
    path = Path(path)
    with CalibrationScene(board, T_wb, intrinsics) as renderer, SessionWriter(path, meta) as writer:
        writer.write_board(board)
        writer.write_event(start_ns, "recording_start", "calibration")
        writer.write_camera_calibration(
            start_ns, intrinsics.K, np.zeros(5), intrinsics.width, intrinsics.height
        )
        for t_ns, T in zip(head_ns, T_wh_head, strict=True):
            writer.write_head_pose(t_ns, T)
        for t_ns, T in zip(image_ns, T_wh_images, strict=True):
            rgb = renderer.render(T @ T_hc)
            writer.write_image(t_ns, _encode_jpeg(rgb, rng_pixels, pixel_noise_std, jpeg_quality))
        writer.write_anchor(anchor_ns, T_headset_anchor)
        writer.write_event(end_ns, "recording_stop", "calibration")

    truth = CalibrationTruth(
        session_id=session_id,
        vr_to_camera=invert(T_hc),
        T_headset_camera=T_hc,
        T_world_board=T_wb,
        T_world_headset=T_wh,
        T_world_headset_anchor=T_wh_anchor,
        T_board_anchor=T_board_anchor,
        anchor_noise_mm=float(anchor_noise_mm),
        image_t_ns=tuple(image_ns),
        anchor_t_ns=anchor_ns,
        intrinsics=intrinsics,
        extra={
            "T_world_headset_images": [np.asarray(T).tolist() for T in T_wh_images],
            "anchor_yaw_noise_deg": float(anchor_yaw_noise_deg),
            "anchor_height_noise_mm": float(anchor_height_noise_mm),
        },
    )
    write_json_atomic(truth_path(path), truth.to_json())
    return truth


def _encode_jpeg(rgb: np.ndarray, rng: np.random.Generator, noise_std: float, quality: int) -> bytes:
    image = rgb.astype(np.float32)
    if noise_std > 0:
        image += rng.normal(0.0, noise_std, size=image.shape).astype(np.float32)
    bgr = cv2.cvtColor(np.clip(np.rint(image), 0, 255).astype(np.uint8), cv2.COLOR_RGB2BGR)
    ok, data = cv2.imencode(".jpg", bgr, [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    if not ok:
        raise RuntimeError("JPEG encoding failed")
    return data.tobytes()
