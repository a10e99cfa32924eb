"""Pinhole intrinsics and the OpenCV <-> MuJoCo camera-frame conversion.

Everywhere in the project a camera frame is the **OpenCV optical frame**: x right, y down, z
forward. MuJoCo cameras look along their local -z with y up, so a MuJoCo camera body frame is the
OpenCV frame rotated by pi about x.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import matmul, norm

# Rotation taking OpenCV optical axes to MuJoCo camera axes (and back: it is its own inverse).
OPENCV_TO_MUJOCO_CAMERA = np.diag([1.0, -1.0, -1.0])


@dataclass(frozen=True)
class CameraIntrinsics:
    """Pinhole intrinsics at a given image size (no distortion in simulation)."""

    width: int
    height: int
    fx: float
    fy: float
    cx: float
    cy: float

    @classmethod
    def zed2_like(cls, width: int = 1280, height: int = 720) -> CameraIntrinsics:
        """ZED2 left camera at HD720 (fx = fy about 527 px), scaled to the requested size."""
        scale_x, scale_y = width / 1280.0, height / 720.0
        return cls(width, height, 527.0 * scale_x, 527.0 * scale_y, (width - 1) / 2.0, (height - 1) / 2.0)

    @property
    def K(self) -> FloatArray:  # noqa: N802 - the conventional name of the intrinsic matrix
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def fovy_deg(self) -> float:
        return math.degrees(2.0 * math.atan(self.height / (2.0 * self.fy)))

    def mjcf_attributes(self) -> dict[str, str]:
        """Attributes for an MJCF ``<camera>`` that renders exactly these intrinsics."""
        return {
            "resolution": f"{self.width} {self.height}",
            "focalpixel": f"{self.fx:.6f} {self.fy:.6f}",
            # MuJoCo measures the principal point from the image centre, in pixels.
            "principalpixel": (
                f"{self.cx - (self.width - 1) / 2.0:.6f} {self.cy - (self.height - 1) / 2.0:.6f}"
            ),
            "sensorsize": f"{self.width * 1e-6:.9f} {self.height * 1e-6:.9f}",
        }


def opencv_pose_to_mujoco(T_world_cam_cv: FloatArray) -> FloatArray:
    """World pose of an OpenCV optical frame -> world pose of the equivalent MuJoCo camera frame."""
    out = np.array(T_world_cam_cv, dtype=np.float64, copy=True)
    out[:3, :3] = matmul(out[:3, :3], OPENCV_TO_MUJOCO_CAMERA)
    return out


def mujoco_pose_to_opencv(T_world_cam_mj: FloatArray) -> FloatArray:
    """Inverse of :func:`opencv_pose_to_mujoco`."""
    return opencv_pose_to_mujoco(T_world_cam_mj)


def look_at_opencv(
    eye: FloatArray, target: FloatArray, up: FloatArray | None = None, roll_rad: float = 0.0
) -> FloatArray:
    """World pose (4x4) of an OpenCV optical frame at ``eye`` looking at ``target`` (image "up" as
    close to ``up`` as possible, default +z), rolled by ``roll_rad`` about the optical axis."""
    eye = np.asarray(eye, dtype=np.float64)
    z = np.asarray(target, dtype=np.float64) - eye
    z /= norm(z)
    x = np.cross(z, np.array([0.0, 0.0, 1.0]) if up is None else np.asarray(up, dtype=np.float64))
    length = norm(x)
    if length < 1e-9:
        raise ValueError("look_at: the viewing direction is parallel to up")
    x /= length
    y = np.cross(z, x)
    c, s = math.cos(roll_rad), math.sin(roll_rad)
    R = matmul(np.stack([x, y, z], axis=1), np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]]))
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = eye
    return T


def project(K: FloatArray, T_world_camera: FloatArray, points_world: FloatArray) -> FloatArray:
    """Pixel coordinates (N, 2) of world points through an OpenCV camera (no distortion)."""
    pts = np.atleast_2d(np.asarray(points_world, dtype=np.float64))
    R, t = T_world_camera[:3, :3], T_world_camera[:3, 3]
    cam = matmul(pts - t, R)
    uvw = matmul(cam, np.asarray(K, dtype=np.float64).T)
    return uvw[:, :2] / uvw[:, 2:3]
