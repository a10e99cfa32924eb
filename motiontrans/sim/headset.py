"""The VR headset with the ZED rigidly mounted on it, and how a seated user's head moves.

Frames (used the same way by the simulator, the calibration and the ingest stage):

- ``vr_world``: the headset's tracking world, OpenXR-like: right-handed, +y up, a seated user
  facing -z.
- ``headset``: the headset's own frame (OpenXR view convention): x right, y up, looking along -z.
- ``camera``: the ZED left camera, OpenCV optical frame: x right, y down, z forward.

``T_a_b`` maps frame-b points into frame a. The simulator renders in a MuJoCo world that is z-up
(``motiontrans.sim.scenes``: table top z = 0, the user at -x looking along +x, +y the user's left,
workspace centred at (0.5, 0, 0)); ``T_SIM_VR`` is the fixed transform between the two (vr +y up ->
sim +z, vr -z forward -> sim +x, vr +x right -> sim -y; the vr floor 0.75 m below the table top),
so the camera's OpenCV pose in the sim world is ``T_SIM_VR @ T_world_headset @ T_headset_camera``
(:func:`sim_camera_pose`).

The real ZED is clipped onto the headset by hand, so every session has a slightly different mount:
``sample_mount`` draws a nominal mount plus a small remount perturbation that the pipeline can only
recover through the VR -> camera calibration.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import compose, matmul, norm

# vr_world (y up, floor at y = 0) -> MuJoCo sim world (z up, table top at z = 0).
T_SIM_VR: FloatArray = np.array(
    [
        [0.0, 0.0, -1.0, 0.05],
        [-1.0, 0.0, 0.0, 0.0],
        [0.0, 1.0, 0.0, -0.75],
        [0.0, 0.0, 0.0, 1.0],
    ]
)

# World "up" in vr_world.
VR_UP: FloatArray = np.array([0.0, 1.0, 0.0])

# Top-surface centre of the table in vr_world used by default (table top 0.75 m above the floor, 45 cm
# in front of the tracking origin; the sim world's workspace centre); the seated user's head sits
# near the tracking origin.
DEFAULT_TABLE_CENTER: tuple[float, float, float] = (0.0, 0.75, -0.45)


@dataclass(frozen=True)
class MountConfig:
    """Nominal ZED mount on the headset and the size of the per-session remount perturbation."""

    # ZED left lens in the headset frame: 6 cm to the left (half the ZED2 baseline), a little below
    # and about 9 cm in front of the headset origin (the front of the visor).
    translation_m: tuple[float, float, float] = (-0.06, -0.025, -0.09)
    # The ZED looks forward, tilted down relative to the headset's view direction.
    pitch_down_deg: float = 15.0
    # Remount perturbation: per-axis standard deviations (translation in the headset frame, rotation
    # as a rotation vector in the camera frame); typical sizes about 3.5 mm and 1 degree.
    perturb_translation_mm: float = 2.0
    perturb_rotation_deg: float = 0.6


def camera_rotation_in_headset(pitch_down_deg: float) -> FloatArray:
    """R_headset_camera for a camera looking along the headset's -z, pitched down by the angle."""
    th = math.radians(pitch_down_deg)
    c, s = math.cos(th), math.sin(th)
    # Columns: camera x (= headset x), camera y (down, tilted back), camera z (forward, tilted down).
    return np.array([[1.0, 0.0, 0.0], [0.0, -c, -s], [0.0, s, -c]])


def nominal_mount(config: MountConfig = MountConfig()) -> FloatArray:
    """T_headset_camera of the nominal (unperturbed) mount."""
    T = np.eye(4)
    T[:3, :3] = camera_rotation_in_headset(config.pitch_down_deg)
    T[:3, 3] = config.translation_m
    return T


def sample_mount(rng: np.random.Generator, config: MountConfig = MountConfig()) -> FloatArray:
    """T_headset_camera of one session: the nominal mount plus a small random remount."""
    T = nominal_mount(config)
    dt = rng.normal(0.0, config.perturb_translation_mm * 1e-3, size=3)
    dr = rng.normal(0.0, math.radians(config.perturb_rotation_deg), size=3)
    T[:3, :3] = matmul(T[:3, :3], Rotation.from_rotvec(dr).as_matrix())
    T[:3, 3] += dt
    return T


def look_at_camera_rotation(eye: ArrayLike, target: ArrayLike, roll_rad: float = 0.0) -> FloatArray:
    """R_world_camera (OpenCV optical) looking from ``eye`` at ``target`` with vr_world's +y up."""
    eye = np.asarray(eye, dtype=np.float64)
    target = np.asarray(target, dtype=np.float64)
    z = target - eye
    z /= norm(z)
    x = np.cross(z, VR_UP)
    length = norm(x)
    if length < 1e-9:
        raise ValueError("look_at: viewing direction is parallel to up")
    x /= length
    y = np.cross(z, x)
    R = np.stack([x, y, z], axis=1)
    return matmul(R, Rotation.from_rotvec([0.0, 0.0, roll_rad]).as_matrix())


@dataclass(frozen=True)
class ViewpointConfig:
    """Where a seated user's head sits relative to the table spot they look at (vr_world, metres)."""

    distance_m: tuple[float, float] = (0.38, 0.48)  # horizontal, towards the user (+z)
    height_m: tuple[float, float] = (0.40, 0.50)  # head above the table spot
    lateral_m: float = 0.05  # uniform +- along x
    target_jitter_m: float = 0.03  # uniform +- on the aim point in the table plane
    roll_deg: float = 3.0  # uniform +- head roll
    # The aim makes the *nominal* camera's optical axis hit the aim point.
    mount: MountConfig = field(default_factory=MountConfig)


def viewpoint(
    table_center: ArrayLike,
    *,
    lateral_m: float,
    height_m: float,
    distance_m: float,
    aim_offset_m: ArrayLike = (0.0, 0.0),
    roll_rad: float = 0.0,
    mount: MountConfig = MountConfig(),
) -> FloatArray:
    """T_world_headset with the head at ``table_center + (lateral, height, distance)`` (vr_world) and
    the *nominal* camera's optical axis through ``table_center + (aim_x, 0, aim_z)``."""
    center = np.asarray(table_center, dtype=np.float64)
    head = center + np.array([lateral_m, height_m, distance_m])
    aim_offset = np.asarray(aim_offset_m, dtype=np.float64)
    aim = center + np.array([aim_offset[0], 0.0, aim_offset[1]])
    T_headset_camera = nominal_mount(mount)
    # The camera sits a few cm from the head origin, in the head's rotating frame: a few fixed-point
    # passes put the camera's own optical axis through the aim point (converges to well below 1 um).
    R_world_headset = np.eye(3)
    for _ in range(8):
        eye = head + matmul(R_world_headset, T_headset_camera[:3, 3])
        R_world_headset = matmul(look_at_camera_rotation(eye, aim, roll_rad), T_headset_camera[:3, :3].T)
    T = np.eye(4)
    T[:3, :3] = R_world_headset
    T[:3, 3] = head
    return T


def nominal_viewpoint(table_center: ArrayLike, config: ViewpointConfig = ViewpointConfig()) -> FloatArray:
    """The middle of the config's ranges: head centred, aim on ``table_center``, no roll."""
    return viewpoint(
        table_center,
        lateral_m=0.0,
        height_m=float(np.mean(config.height_m)),
        distance_m=float(np.mean(config.distance_m)),
        mount=config.mount,
    )


def sample_viewpoint(
    rng: np.random.Generator, table_center: ArrayLike, config: ViewpointConfig = ViewpointConfig()
) -> FloatArray:
    """T_world_headset of a seated user looking at ``table_center`` (a point in vr_world).

    Each call is a new take's viewpoint: head position, aim point and roll vary within the config's
    ranges; the nominal camera looks at the aim point so the table spot lands near the image centre.
    """
    lateral = rng.uniform(-config.lateral_m, config.lateral_m)
    height = rng.uniform(*config.height_m)
    distance = rng.uniform(*config.distance_m)
    jitter = rng.uniform(-config.target_jitter_m, config.target_jitter_m, size=2)
    roll = math.radians(rng.uniform(-config.roll_deg, config.roll_deg))
    return viewpoint(
        table_center,
        lateral_m=lateral,
        height_m=height,
        distance_m=distance,
        aim_offset_m=jitter,
        roll_rad=roll,
        mount=config.mount,
    )


def sim_camera_pose(T_world_headset: ArrayLike, T_headset_camera: ArrayLike) -> FloatArray:
    """The camera's OpenCV-optical pose in the MuJoCo sim world (feed to ``opencv_pose_to_mujoco``)."""
    return compose(T_SIM_VR, T_world_headset, T_headset_camera)


@dataclass(frozen=True)
class HeadMotionConfig:
    """Small, smooth in-take head motion: a sum of sinusoids per degree of freedom."""

    translation_mm: float = 8.0  # standard deviation per axis over a take
    rotation_deg: float = 1.5  # standard deviation per axis (rotation vector) over a take
    frequency_hz: tuple[float, float] = (0.1, 0.8)
    n_components: int = 3


# A user asked to sit still while the calibration images are taken.
CALIBRATION_HEAD_MOTION = HeadMotionConfig(translation_mm=1.5, rotation_deg=0.3)


def head_motion(
    rng: np.random.Generator, times: ArrayLike, config: HeadMotionConfig = HeadMotionConfig()
) -> FloatArray:
    """Perturbations D(t) (N, 4, 4) in the headset frame at ``times`` (seconds, float).

    Apply as ``T_world_headset(t) = T_world_headset_nominal @ D(t)``. Each of the 6 degrees of freedom
    is a sum of ``n_components`` sinusoids with random frequency and phase, scaled so its standard
    deviation over a long take is the configured one; the motion is smooth (no jumps between samples).
    """
    t = np.asarray(times, dtype=np.float64).reshape(-1)
    k = config.n_components
    freqs = rng.uniform(*config.frequency_hz, size=(6, k))
    phases = rng.uniform(0.0, 2.0 * math.pi, size=(6, k))
    weights = rng.uniform(0.5, 1.0, size=(6, k))
    # A sinusoid of amplitude a has standard deviation a / sqrt(2); normalise each dof's weights.
    weights *= math.sqrt(2.0) / np.linalg.norm(weights, axis=1, keepdims=True)
    waves = np.einsum("dk,dkn->nd", weights, np.sin(2.0 * math.pi * freqs[..., None] * t + phases[..., None]))
    out = np.zeros((len(t), 4, 4))
    out[:, :3, :3] = Rotation.from_rotvec(waves[:, 3:] * math.radians(config.rotation_deg)).as_matrix()
    out[:, :3, 3] = waves[:, :3] * config.translation_mm * 1e-3
    out[:, 3, 3] = 1.0
    return out
