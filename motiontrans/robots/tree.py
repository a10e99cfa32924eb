"""A small neutral description of the robot's kinematic tree, built from ``params`` only.

Both writers (MJCF in ``mjcf.py``, URDF in ``urdf.py``) serialise this same tree, so the link
frames, joint axes, limits, masses and inertias are identical in MuJoCo and pinocchio by
construction. A *frame link* (no joint, no shapes, no mass: the flange and the fingertips) becomes
a site in MJCF and a massless link on a fixed joint in URDF, so it is a named frame in both.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.robots import params as P
from motiontrans.robots.portable import dot, norm

Vec3 = tuple[float, float, float]
Mat3 = tuple[Vec3, Vec3, Vec3]
IDENTITY3: Mat3 = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))

ARM_RGBA = (0.92, 0.92, 0.94, 1.0)
ARM_DARK_RGBA = (0.25, 0.25, 0.28, 1.0)
HAND_RGBA = (0.18, 0.18, 0.2, 1.0)
FINGER_RGBA = (0.75, 0.75, 0.78, 1.0)


@dataclass(frozen=True)
class Shape:
    """A primitive shape in its link frame.

    ``capsule``/``cylinder``: segment ``p0 -> p1`` with ``radius``; ``box``: centre ``p0`` and
    half sizes ``p1`` (axis-aligned in the link frame).
    """

    kind: str
    p0: Vec3
    p1: Vec3
    radius: float
    rgba: tuple[float, float, float, float]
    friction: tuple[float, float, float] | None = None

    def volume(self) -> float:
        if self.kind == "box":
            hx, hy, hz = self.p1
            return 8.0 * hx * hy * hz
        length = norm(np.subtract(self.p1, self.p0))
        extra = 4.0 / 3.0 * self.radius if self.kind == "capsule" else 0.0
        return math.pi * self.radius**2 * (length + extra)

    def centre(self) -> FloatArray:
        if self.kind == "box":
            return np.array(self.p0, dtype=np.float64)
        return 0.5 * (np.array(self.p0) + np.array(self.p1))

    def inertia_about_centre(self, mass: float) -> FloatArray:
        """Inertia (3x3, link axes) about the shape centre; a capsule counts as a cylinder of the
        same volume (close enough for simulation stability, which is all it is used for)."""
        if self.kind == "box":
            hx, hy, hz = self.p1
            return mass / 3.0 * np.diag([hy**2 + hz**2, hx**2 + hz**2, hx**2 + hy**2])
        axis = np.subtract(self.p1, self.p0).astype(np.float64)
        length = norm(axis)
        height = length + (4.0 / 3.0 * self.radius if self.kind == "capsule" else 0.0)
        r = self.radius
        i_axial = 0.5 * mass * r**2
        i_trans = mass * (3.0 * r**2 + height**2) / 12.0
        u = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
        return i_trans * np.eye(3) + (i_axial - i_trans) * np.outer(u, u)


@dataclass(frozen=True)
class Mimic:
    """``q_this = multiplier * q_joint + offset``."""

    joint: str
    multiplier: float
    offset: float = 0.0


@dataclass(frozen=True)
class Joint:
    name: str
    axis: Vec3
    lower: float
    upper: float
    velocity: float
    effort: float
    damping: float
    armature: float
    kp: float = 0.0
    kv: float = 0.0
    mimic: Mimic | None = None

    @property
    def actuated(self) -> bool:
        return self.mimic is None


@dataclass(frozen=True)
class Link:
    name: str
    parent: str | None
    pos: Vec3 = (0.0, 0.0, 0.0)
    rot: Mat3 = IDENTITY3
    joint: Joint | None = None
    shapes: tuple[Shape, ...] = ()
    mass: float = 0.0
    site: bool = False  # MJCF: also put a site of the same name at the link origin

    @property
    def is_frame(self) -> bool:
        return self.joint is None and not self.shapes and self.mass == 0.0

    def inertial(self) -> tuple[FloatArray, FloatArray]:
        """Centre of mass (3,) and inertia about it (3x3), the mass spread over the shapes by volume."""
        volumes = np.array([s.volume() for s in self.shapes])
        masses = self.mass * volumes / volumes.sum()
        centres = np.array([s.centre() for s in self.shapes])
        com = (masses[:, None] * centres).sum(axis=0) / self.mass
        inertia = np.zeros((3, 3))
        for shape, m, c in zip(self.shapes, masses, centres, strict=True):
            d = c - com
            inertia += shape.inertia_about_centre(m) + m * (dot(d, d) * np.eye(3) - np.outer(d, d))
        return com, inertia


@dataclass(frozen=True)
class RobotTree:
    """Links in parent-before-child order (the order the writers emit them)."""

    name: str
    links: tuple[Link, ...]
    by_name: dict[str, Link] = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "by_name", {link.name: link for link in self.links})

    @property
    def root(self) -> Link:
        return self.links[0]

    def children(self, name: str) -> Iterator[Link]:
        return (link for link in self.links if link.parent == name)

    def joints(self) -> Iterator[Joint]:
        return (link.joint for link in self.links if link.joint is not None)


def _as3(v: FloatArray | Vec3) -> Vec3:
    return (float(v[0]), float(v[1]), float(v[2]))


def _as_mat3(R: FloatArray) -> Mat3:
    return (_as3(R[0]), _as3(R[1]), _as3(R[2]))


def _shrink(p0: Vec3, p1: Vec3, by: float) -> Vec3:
    """``p1`` moved ``by`` towards ``p0``: a capsule ending there has its surface at ``p1``."""
    a, b = np.array(p0), np.array(p1)
    d = b - a
    return _as3(b - by * d / norm(d))


def _shape(spec: tuple[str, Vec3, Vec3, float], rgba, friction=None) -> Shape:
    kind, p0, p1, radius = spec
    return Shape(kind, p0, p1, radius, rgba, friction)


# --------------------------------------------------------------------------------------------


def _arm_links() -> list[Link]:
    links = [
        Link(
            "panda_link0",
            None,
            shapes=tuple(_shape(s, ARM_DARK_RGBA) for s in P.PANDA_LINK_SHAPES[0]),
            mass=P.PANDA_LINK_MASSES[0],
        )
    ]
    for i, row in enumerate(P.PANDA_DH):
        pos, R = row.origin()
        joint = Joint(
            name=P.PANDA_JOINT_NAMES[i],
            axis=(0.0, 0.0, 1.0),
            lower=P.PANDA_JOINT_LOWER[i],
            upper=P.PANDA_JOINT_UPPER[i],
            velocity=P.PANDA_VELOCITY_LIMIT[i],
            effort=P.PANDA_EFFORT_LIMIT[i],
            damping=P.PANDA_DAMPING,
            armature=P.PANDA_ARMATURE,
            kp=P.PANDA_KP[i],
            kv=P.PANDA_KV[i],
        )
        rgba = ARM_DARK_RGBA if i == 6 else ARM_RGBA
        links.append(
            Link(
                P.PANDA_LINK_NAMES[i + 1],
                P.PANDA_LINK_NAMES[i],
                pos,
                _as_mat3(R),
                joint,
                tuple(_shape(s, rgba) for s in P.PANDA_LINK_SHAPES[i + 1]),
                P.PANDA_LINK_MASSES[i + 1],
            )
        )
    flange_pos, flange_R = P.PANDA_FLANGE_DH.origin()
    links.append(Link(P.FLANGE_FRAME, "panda_link7", flange_pos, _as_mat3(flange_R)))
    return links


def _hand_joint(name: str, axis: Vec3, lower: float, upper: float, mimic: Mimic | None = None) -> Joint:
    return Joint(
        name=name,
        axis=axis,
        lower=lower,
        upper=upper,
        velocity=P.HAND_VELOCITY_LIMIT,
        effort=P.HAND_FORCE_LIMIT,
        damping=P.HAND_DAMPING,
        armature=P.HAND_ARMATURE,
        kp=P.HAND_KP if mimic is None else 0.0,
        kv=P.HAND_KV if mimic is None else 0.0,
        mimic=mimic,
    )


def _limits(name: str) -> tuple[float, float]:
    i = P.HAND_JOINT_NAMES.index(name)
    return P.HAND_JOINT_LOWER[i], P.HAND_JOINT_UPPER[i]


def _hand_links(parent: str | None, pos: Vec3 = (0.0, 0.0, 0.0), rot: Mat3 = IDENTITY3) -> list[Link]:
    fr = P.FINGER_FRICTION
    base = P.HAND_BASE_FRAME
    links = [
        Link(
            base,
            parent,
            pos,
            rot,
            shapes=tuple(_shape(s, HAND_RGBA, fr) for s in P.HAND_PALM_SHAPES),
            mass=P.HAND_PALM_MASS,
            site=True,
        )
    ]
    for finger in P.FINGERS:
        prox_name = f"hand_{finger.name}_proximal"
        inter_name = f"hand_{finger.name}_intermediate"
        lo, hi = _limits(prox_name)
        r = finger.radius
        links.append(
            Link(
                f"{prox_name}_link",
                base,
                finger.proximal_origin,
                joint=_hand_joint(prox_name, (0.0, 1.0, 0.0), lo, hi),
                shapes=(
                    Shape("capsule", (0.0, 0.0, 0.0), (0.0, 0.0, finger.proximal_length), r, FINGER_RGBA, fr),
                ),
                mass=P.FINGER_PROXIMAL_MASS,
            )
        )
        mimic = Mimic(prox_name, P.FINGER_MIMIC_MULTIPLIER, P.FINGER_MIMIC_OFFSET)
        links.append(
            Link(
                f"{inter_name}_link",
                f"{prox_name}_link",
                (0.0, 0.0, finger.proximal_length),
                joint=_hand_joint(inter_name, (0.0, 1.0, 0.0), *_mimic_range(mimic, lo, hi), mimic),
                shapes=(
                    Shape(
                        "capsule",
                        (0.0, 0.0, 0.0),
                        _shrink((0, 0, 0), finger.tip_offset, r),
                        r,
                        FINGER_RGBA,
                        fr,
                    ),
                ),
                mass=P.FINGER_INTERMEDIATE_MASS,
            )
        )
        links.append(Link(f"hand_{finger.name}_tip", f"{inter_name}_link", finger.tip_offset))

    th = P.THUMB
    yaw, pitch, inter, dist, tip = (np.array(p) for p in th.joint_points())
    pitch_name, yaw_name = "hand_thumb_proximal_pitch", "hand_thumb_proximal_yaw"
    r = th.radius
    links.append(
        Link(
            f"{yaw_name}_link",
            base,
            _as3(yaw),
            joint=_hand_joint(yaw_name, th.yaw_axis, *_limits(yaw_name)),
            shapes=(Shape("capsule", (0.0, 0.0, 0.0), _as3(pitch - yaw), r, HAND_RGBA, fr),),
            mass=P.THUMB_YAW_MASS,
        )
    )
    lo, hi = _limits(pitch_name)
    links.append(
        Link(
            f"{pitch_name}_link",
            f"{yaw_name}_link",
            _as3(pitch - yaw),
            joint=_hand_joint(pitch_name, th.bend_axis, lo, hi),
            shapes=(Shape("capsule", (0.0, 0.0, 0.0), _as3(inter - pitch), r, FINGER_RGBA, fr),),
            mass=P.THUMB_PROXIMAL_MASS,
        )
    )
    m_inter = Mimic(pitch_name, P.THUMB_INTERMEDIATE_MULTIPLIER)
    links.append(
        Link(
            "hand_thumb_intermediate_link",
            f"{pitch_name}_link",
            _as3(inter - pitch),
            joint=_hand_joint(
                "hand_thumb_intermediate", th.bend_axis, *_mimic_range(m_inter, lo, hi), m_inter
            ),
            shapes=(Shape("capsule", (0.0, 0.0, 0.0), _as3(dist - inter), r * 0.95, FINGER_RGBA, fr),),
            mass=P.THUMB_INTERMEDIATE_MASS,
        )
    )
    m_dist = Mimic(pitch_name, P.THUMB_DISTAL_MULTIPLIER)
    links.append(
        Link(
            "hand_thumb_distal_link",
            "hand_thumb_intermediate_link",
            _as3(dist - inter),
            joint=_hand_joint("hand_thumb_distal", th.bend_axis, *_mimic_range(m_dist, lo, hi), m_dist),
            shapes=(
                Shape(
                    "capsule",
                    (0.0, 0.0, 0.0),
                    _shrink((0, 0, 0), _as3(tip - dist), r * 0.9),
                    r * 0.9,
                    FINGER_RGBA,
                    fr,
                ),
            ),
            mass=P.THUMB_DISTAL_MASS,
        )
    )
    links.append(Link("hand_thumb_tip", "hand_thumb_distal_link", _as3(tip - dist)))
    return links


def _mimic_range(mimic: Mimic, lo: float, hi: float) -> tuple[float, float]:
    a, b = mimic.multiplier * lo + mimic.offset, mimic.multiplier * hi + mimic.offset
    return min(a, b), max(a, b)


def franka_inspire_tree() -> RobotTree:
    """Arm with the hand on the flange (``T_FLANGE_HANDBASE``)."""
    arm = _arm_links()
    T = P.T_FLANGE_HANDBASE
    hand = _hand_links(P.FLANGE_FRAME, _as3(T[:3, 3]), _as_mat3(T[:3, :3]))
    return RobotTree("franka_inspire", (*arm, *hand))


def franka_tree() -> RobotTree:
    """Arm alone with the hand base as a frame (no hand links): what the arm IK works on."""
    arm = _arm_links()
    T = P.T_FLANGE_HANDBASE
    return RobotTree(
        "franka", (*arm, Link(P.HAND_BASE_FRAME, P.FLANGE_FRAME, _as3(T[:3, 3]), _as_mat3(T[:3, :3])))
    )


def inspire_hand_tree() -> RobotTree:
    """Hand alone, rooted at its base frame."""
    return RobotTree("inspire_hand", tuple(_hand_links(None)))
