"""The single source of truth for the robot: Franka Panda arm + Inspire RH56 right hand.

Every model this package writes (MJCF for MuJoCo, URDF for pinocchio) and every kinematics object is
generated from the constants here, so the simulator and the retargeting/IK code can never disagree.

Frames (all right-handed, metres, radians):

- ``panda_link0``: the arm base, z up, at the bottom of the base cylinder.
- ``panda_link1..7``: Craig (modified) DH frames. The transform of row ``i`` is
  ``Rx(alpha_i) Tx(a_i) Rz(q_i) Tz(d_i)`` (Franka's published convention), i.e. link ``i`` sits at
  ``(a_i, 0, 0) + Rx(alpha_i) (0, 0, d_i)`` in link ``i-1`` with orientation ``Rx(alpha_i)`` and
  joint ``i`` turns about its own z.
- ``panda_flange``: ``Tz(0.107)`` from link 7 (the last DH row), z out of the flange.
- ``hand_base``: the Inspire hand base (wrist end of the hand housing). Fingers point along +z,
  pinky -> index along +y, +x is the palm side (the thumb sits at +x and the fingers flex
  towards +x). It is ``T_FLANGE_HANDBASE`` from the flange: a 2 cm adapter plate and a -45 deg turn
  about the flange z (the same turn Franka's own gripper uses), so at the arm's home pose the palm
  faces the robot's +x.

Inspire joint conventions: every hand joint is 0 at the open/extended hand and grows when the
hand closes. The fingers (index, middle, ring, pinky) turn about +y (flexing the fingertip towards
+x, the palm side). The thumb yaw (``thumb_rotation``) turns about -z at the thumb root (swinging
the thumb from beside the index finger to in front of the palm); the thumb pitch (``thumb_bend``)
and its two mimic joints turn about the x axis of the thumb-yaw link (curling the thumb).

Canonical hand joint order used everywhere in the pipeline (actions, recordings, retargeting
output) is the Inspire hardware order: ``pinky, ring, middle, index, thumb_bend, thumb_rotation``
(see ``HAND_JOINT_ORDER`` / ``HAND_JOINT_NAMES``). Fingertip arrays are ordered thumb, index,
middle, ring, pinky (the MANO tip order 4, 8, 12, 16, 20; see ``FINGERTIP_ORDER``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.contract.poses import invert
from motiontrans.contract.types import FloatArray
from motiontrans.robots.portable import matmul

Vec3 = tuple[float, float, float]

# --------------------------------------------------------------------------------------------
# Franka Panda (REFERENCE 4)
# --------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DHRow:
    """One Craig-DH row: ``Rx(alpha) Tx(a) Rz(q) Tz(d)``."""

    a: float
    d: float
    alpha: float

    def origin(self) -> tuple[Vec3, FloatArray]:
        """Child frame position (in the parent frame) and rotation ``Rx(alpha)`` at q = 0."""
        c, s = math.cos(self.alpha), math.sin(self.alpha)
        R = np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])
        p = np.array([self.a, 0.0, 0.0]) + matmul(R, np.array([0.0, 0.0, self.d]))
        # Exact zeros keep the generated files clean (cos(pi/2) is 6e-17, not 0).
        p = np.where(np.abs(p) < 1e-15, 0.0, p)
        R = np.where(np.abs(R) < 1e-15, 0.0, R)
        return (float(p[0]), float(p[1]), float(p[2])), R


_HALF_PI = math.pi / 2.0

PANDA_DH: tuple[DHRow, ...] = (
    DHRow(0.0, 0.333, 0.0),
    DHRow(0.0, 0.0, -_HALF_PI),
    DHRow(0.0, 0.316, _HALF_PI),
    DHRow(0.0825, 0.0, _HALF_PI),
    DHRow(-0.0825, 0.384, -_HALF_PI),
    DHRow(0.0, 0.0, _HALF_PI),
    DHRow(0.088, 0.0, _HALF_PI),
)
PANDA_FLANGE_DH = DHRow(0.0, 0.107, 0.0)

PANDA_JOINT_NAMES: tuple[str, ...] = tuple(f"panda_joint{i}" for i in range(1, 8))
PANDA_LINK_NAMES: tuple[str, ...] = tuple(f"panda_link{i}" for i in range(0, 8))
PANDA_JOINT_LOWER: tuple[float, ...] = (-2.8973, -1.7628, -2.8973, -3.0718, -2.8973, -0.0175, -2.8973)
PANDA_JOINT_UPPER: tuple[float, ...] = (2.8973, 1.7628, 2.8973, -0.0698, 2.8973, 3.7525, 2.8973)
PANDA_VELOCITY_LIMIT: tuple[float, ...] = (2.175, 2.175, 2.175, 2.175, 2.61, 2.61, 2.61)
# Franka's published torque limits (N m); used as actuator force ranges.
PANDA_EFFORT_LIMIT: tuple[float, ...] = (87.0, 87.0, 87.0, 87.0, 12.0, 12.0, 12.0)
# The usual "ready" posture: flange pointing down in front of the base.
PANDA_HOME_Q: tuple[float, ...] = (0.0, -math.pi / 4, 0.0, -3 * math.pi / 4, 0.0, math.pi / 2, math.pi / 4)
# Approximate link masses (kg) of the real arm (link 0 .. 7).
PANDA_LINK_MASSES: tuple[float, ...] = (2.9, 4.97, 0.65, 3.23, 3.59, 1.23, 1.67, 0.74)

# Primitive collision/visual shapes per arm link, in that link's frame: (kind, p0, p1, radius).
# Capsules between p0 and p1 (cylinders for the flat base and the flange end). They follow the
# DH offsets: e.g. link 3's second capsule runs to joint 4 at (a4, 0, 0) = (0.0825, 0, 0).
PANDA_LINK_SHAPES: tuple[tuple[tuple[str, Vec3, Vec3, float], ...], ...] = (
    (("cylinder", (0.0, 0.0, 0.0), (0.0, 0.0, 0.14), 0.075),),
    (("capsule", (0.0, 0.0, -0.19), (0.0, 0.0, -0.02), 0.06),),
    (
        ("capsule", (0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.06),
        ("capsule", (0.0, 0.0, 0.0), (0.0, -0.17, 0.0), 0.06),
    ),
    (
        ("capsule", (0.0, 0.0, -0.15), (0.0, 0.0, -0.02), 0.06),
        ("capsule", (0.0, 0.0, 0.0), (0.0825, 0.0, 0.0), 0.055),
    ),
    (
        ("capsule", (0.0, 0.0, -0.06), (0.0, 0.0, 0.06), 0.055),
        ("capsule", (0.0, 0.0, 0.0), (-0.0825, 0.12, 0.0), 0.055),
    ),
    (("capsule", (0.0, 0.0, -0.26), (0.0, 0.0, -0.02), 0.05),),
    (
        ("capsule", (0.0, 0.0, -0.05), (0.0, 0.0, 0.04), 0.05),
        ("capsule", (0.0, 0.0, 0.0), (0.088, 0.0, 0.0), 0.045),
    ),
    (("cylinder", (0.0, 0.0, -0.03), (0.0, 0.0, 0.107), 0.045),),
)

# Simulation-only joint dynamics and servo gains for the arm (MuJoCo); similar in spirit to the
# public Panda models: stiff position servos with joint damping, reflected rotor inertia as
# armature, gravity compensated (the real arm compensates gravity in firmware).
PANDA_DAMPING = 5.0
PANDA_ARMATURE = 0.1
PANDA_KP: tuple[float, ...] = (4500.0, 4500.0, 3500.0, 3500.0, 2000.0, 2000.0, 2000.0)
PANDA_KV: tuple[float, ...] = (450.0, 450.0, 350.0, 350.0, 200.0, 200.0, 200.0)

# --------------------------------------------------------------------------------------------
# Mounting flange -> hand base
# --------------------------------------------------------------------------------------------

MOUNT_OFFSET_Z = 0.02  # adapter plate thickness (m)
MOUNT_YAW = -math.pi / 4  # turn about the flange z (rad)


def _rz(angle: float) -> FloatArray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def _pose(R: FloatArray, p: Vec3 | FloatArray) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = p
    return T


def flange_to_hand_base() -> FloatArray:
    """``T_flange_handbase`` (4x4): a new array each call (the constant must not be mutated)."""
    return _pose(_rz(MOUNT_YAW), (0.0, 0.0, MOUNT_OFFSET_Z))


T_FLANGE_HANDBASE: FloatArray = flange_to_hand_base()
T_FLANGE_HANDBASE.setflags(write=False)

# --------------------------------------------------------------------------------------------
# Inspire RH56 right hand (REFERENCE 4)
# --------------------------------------------------------------------------------------------

# Canonical (hardware) order of the 6 actuated hand joints.
HAND_JOINT_ORDER: tuple[str, ...] = ("pinky", "ring", "middle", "index", "thumb_bend", "thumb_rotation")
# Model joint names, in the canonical order.
HAND_JOINT_NAMES: tuple[str, ...] = (
    "hand_pinky_proximal",
    "hand_ring_proximal",
    "hand_middle_proximal",
    "hand_index_proximal",
    "hand_thumb_proximal_pitch",
    "hand_thumb_proximal_yaw",
)
HAND_JOINT_LOWER: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)
HAND_JOINT_UPPER: tuple[float, ...] = (1.47, 1.47, 1.47, 1.47, 0.6, 1.308)
HAND_OPEN_Q: tuple[float, ...] = (0.0,) * 6

FINGERTIP_ORDER: tuple[str, ...] = ("thumb", "index", "middle", "ring", "pinky")
# Fingertip frame names: URDF links (pinocchio frames) and MJCF sites carry the same name.
FINGERTIP_FRAMES: tuple[str, ...] = tuple(f"hand_{f}_tip" for f in FINGERTIP_ORDER)
HAND_BASE_FRAME = "hand_base"
FLANGE_FRAME = "panda_flange"

# Finger mimic: intermediate = 1.06399 * proximal - 0.04545
FINGER_MIMIC_MULTIPLIER = 1.06399
FINGER_MIMIC_OFFSET = -0.04545
# Thumb mimics (of the pitch joint): intermediate = 1.334 * pitch, distal = 0.667 * pitch
THUMB_INTERMEDIATE_MULTIPLIER = 1.334
THUMB_DISTAL_MULTIPLIER = 0.667

FINGER_PROXIMAL_LENGTH = 0.032  # proximal -> intermediate joint (m)


@dataclass(frozen=True)
class FingerParams:
    """One of the four two-link fingers.

    The proximal joint sits at ``proximal_origin`` in the hand base frame. The proximal link runs
    ``proximal_length`` along +z to the intermediate joint. The intermediate link ends at the
    fingertip, ``tip_length`` away; its tip offset is tilted by ``-FINGER_MIMIC_OFFSET`` about +y so
    that at q = 0 (where the mimic puts the intermediate joint at -0.04545 rad) the finger is
    straight and the tip lands exactly at ``tip_at_zero``.
    """

    name: str
    proximal_origin: Vec3
    tip_length: float
    proximal_length: float = FINGER_PROXIMAL_LENGTH
    radius: float = 0.0085

    @property
    def tip_offset(self) -> Vec3:
        """Fingertip in the intermediate-link frame."""
        tilt = -FINGER_MIMIC_OFFSET
        return (self.tip_length * math.sin(tilt), 0.0, self.tip_length * math.cos(tilt))

    @property
    def tip_at_zero(self) -> Vec3:
        x, y, z = self.proximal_origin
        return (x, y, z + self.proximal_length + self.tip_length)


# Fingertips at q = 0: index (0.003, 0.029, 0.214), middle z 0.217, pinky (0.003, -0.039, 0.204);
# middle and ring spaced evenly between index and pinky.
FINGERS: tuple[FingerParams, ...] = (
    FingerParams("index", (0.003, 0.029, 0.137), 0.045),
    FingerParams("middle", (0.003, 0.0063, 0.137), 0.048),
    FingerParams("ring", (0.003, -0.0163, 0.135), 0.045),
    FingerParams("pinky", (0.003, -0.039, 0.135), 0.037, radius=0.0075),
)


@dataclass(frozen=True)
class ThumbParams:
    """The thumb: yaw joint -> pitch joint -> intermediate -> distal -> tip.

    All positions are in the hand base frame at q = 0, where every thumb link frame is aligned with
    the hand base. The yaw axis is -z through ``yaw_origin``. The pitch, intermediate and distal
    joints lie on the straight line from ``pitch_origin`` to ``tip_at_zero`` (in the plane
    x = 0.044) and turn about +x of the yaw link, so they always stay perpendicular to the thumb.
    """

    yaw_origin: Vec3 = (0.012, 0.020, 0.066)
    pitch_origin: Vec3 = (0.044, 0.034, 0.074)
    tip_at_zero: Vec3 = (0.044, 0.113, 0.119)
    # Fractions of the pitch -> tip distance covered by the proximal and intermediate links.
    proximal_fraction: float = 0.53
    intermediate_fraction: float = 0.20
    yaw_axis: Vec3 = (0.0, 0.0, -1.0)
    bend_axis: Vec3 = (1.0, 0.0, 0.0)
    radius: float = 0.0095

    def joint_points(self) -> tuple[Vec3, Vec3, Vec3, Vec3, Vec3]:
        """yaw, pitch, intermediate, distal joint positions and the tip at q = 0."""
        p = np.array(self.pitch_origin)
        d = np.array(self.tip_at_zero) - p
        inter = p + self.proximal_fraction * d
        dist = inter + self.intermediate_fraction * d
        as3 = lambda v: (float(v[0]), float(v[1]), float(v[2]))  # noqa: E731
        return self.yaw_origin, self.pitch_origin, as3(inter), as3(dist), self.tip_at_zero


THUMB = ThumbParams()

# Palm shapes in the hand base frame: (kind, p0, p1, radius) like the arm, boxes as
# ("box", centre, half_sizes, 0).
HAND_PALM_SHAPES: tuple[tuple[str, Vec3, Vec3, float], ...] = (
    ("cylinder", (0.0, 0.0, 0.0), (0.0, 0.0, 0.03), 0.035),
    ("box", (0.0, -0.005, 0.083), (0.017, 0.047, 0.052), 0.0),
)

# Masses (kg): the real hand weighs about 0.55 kg, most of it in the housing (actuators).
HAND_PALM_MASS = 0.42
FINGER_PROXIMAL_MASS = 0.015
FINGER_INTERMEDIATE_MASS = 0.012
THUMB_YAW_MASS = 0.012
THUMB_PROXIMAL_MASS = 0.015
THUMB_INTERMEDIATE_MASS = 0.008
THUMB_DISTAL_MASS = 0.008

# Simulation-only joint dynamics and servos of the hand (MuJoCo). Forces are limited to roughly
# the Inspire's ~10 N fingertip force at ~0.08 m lever.
HAND_DAMPING = 0.05
HAND_ARMATURE = 0.002
HAND_KP = 4.0
HAND_KV = 0.1
HAND_FORCE_LIMIT = 1.2  # N m per actuated joint
HAND_VELOCITY_LIMIT = 3.0  # rad/s (URDF only)
FINGER_FRICTION: tuple[float, float, float] = (1.2, 0.01, 0.0002)

# --------------------------------------------------------------------------------------------
# Human stabilised wrist frame -> robot hand base
# --------------------------------------------------------------------------------------------

# The stabilised wrist frame of a *right* human hand (see motiontrans.human.keypoints) has x from
# the thumb/index side towards the pinky, z along the middle finger and y = z x x out of the palm,
# origin at the wrist keypoint. The robot hand base has z along the fingers, y towards the index
# (= -x_human) and x out of the palm (= y_human), so the rotation is +90 deg about z. The origins
# coincide: the robot hand base (the wrist end of its housing) takes the place of the human wrist.
# Usage: T_world_handbase = T_world_stabwrist @ T_STABWRIST_HANDBASE.
T_STABWRIST_HANDBASE: FloatArray = _pose(_rz(math.pi / 2), (0.0, 0.0, 0.0))
T_STABWRIST_HANDBASE[np.abs(T_STABWRIST_HANDBASE) < 1e-15] = 0.0
T_STABWRIST_HANDBASE.setflags(write=False)


def hand_base_from_stabilised_wrist(T_world_stabwrist: FloatArray) -> FloatArray:
    """Pose the robot hand base should take for a human stabilised wrist pose (..., 4, 4)."""
    return matmul(T_world_stabwrist, T_STABWRIST_HANDBASE)


def hand_base_from_flange(T_world_flange: FloatArray) -> FloatArray:
    """``T_world_handbase`` for flange pose(s) (..., 4, 4)."""
    return matmul(T_world_flange, T_FLANGE_HANDBASE)


def flange_from_hand_base(T_world_handbase: FloatArray) -> FloatArray:
    """``T_world_flange`` for hand base pose(s) (..., 4, 4)."""
    return matmul(T_world_handbase, invert(T_FLANGE_HANDBASE))


def finger_mimic(q_proximal: float | FloatArray) -> float | FloatArray:
    """Intermediate finger joint angle(s) for proximal angle(s)."""
    return FINGER_MIMIC_MULTIPLIER * q_proximal + FINGER_MIMIC_OFFSET


def clip_hand_q(q: FloatArray) -> FloatArray:
    """Clip canonical-order hand joint values (..., 6) to the joint limits."""
    return np.clip(q, np.asarray(HAND_JOINT_LOWER), np.asarray(HAND_JOINT_UPPER))
