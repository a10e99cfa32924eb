"""Primitive-geometry props: the objects the tasks use and the scenes' distractors.

Every prop is one MuJoCo body whose origin lies on the table at the prop's footprint centre
(z = 0 is the resting contact with the table) with +z up, so a resting prop's body height is its
height above the table. Props are either *movable* (free joint; can be grasped, pushed, dropped) or
*static* (mocap body: fixed in the physics but placed anew at every reset, so one compiled model
serves every arrangement). Articulated props (laptop lid, stapler arm, mouse button) are static
bases with hinged/sliding children.

Collision bits follow :mod:`motiontrans.robots.mjcf`: robot (and avatar) geoms have ``contype=2
conaffinity=1`` and scene geoms MuJoCo's default 1/1, so the hand touches props and the table but
never itself. The grasp assist (:mod:`motiontrans.sim.grasp`) may switch a held prop to
``HELD_COLLISION`` (still touching the world, no longer the hand).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.sim.mjcf import attrs, num, vec

Rgba = tuple[float, float, float, float]

PROP_COLLISION = {"contype": 1, "conaffinity": 1}
# A held prop: contype & 1 == 0 and conaffinity & 2 == 0 (no hand contact), conaffinity 1 (world).
HELD_COLLISION = {"contype": 4, "conaffinity": 1}
VISUAL_ONLY = {"contype": 0, "conaffinity": 0, "group": 1, "mass": 0}
# Default prop material values: a little friction/softness so that stacked/placed props settle.
PROP_FRICTION = (1.0, 0.01, 0.001)


@dataclass(frozen=True)
class Prop:
    """One prop's model text and the geometric facts tasks and predicates need.

    Heights are above the table top. ``support_z`` is where a placed object comes to rest (pad or
    platform top, container floor); ``rim_z`` is the highest point a placed object must clear
    (container rim; equals ``support_z`` for flat supports); ``inner_radius`` is the radius of the
    region that counts as "on/in" the prop. ``grasp_z`` and ``grasp_width`` describe where and how
    wide a top-down grasp takes a movable prop.
    """

    name: str
    body_xml: str
    movable: bool
    radius: float
    height: float
    support_z: float = 0.0
    rim_z: float = 0.0
    inner_radius: float = 0.0
    grasp_z: float = 0.0
    grasp_width: float = 0.0
    joints: tuple[str, ...] = ()
    # "circle": the inner region is a disc of ``inner_radius``; "square": a square of half-size
    # ``inner_radius`` in the prop's own axes (pads, platforms, boxes).
    shape: str = "circle"
    # Extra named points in the prop frame (press points, pour mouth, ...).
    points: dict[str, tuple[float, float, float]] = field(default_factory=dict)

    def inside(
        self,
        placement_xy_yaw: tuple[float, float, float],
        points_xy: np.ndarray,
        scale: float = 1.0,
        margin: float = 0.0,
    ) -> np.ndarray:
        """Which world points (N, 2) lie in the inner region (scaled, grown by ``margin``) of this
        prop placed at (x, y, yaw)."""
        x, y, yaw = placement_xy_yaw
        d = np.atleast_2d(np.asarray(points_xy, dtype=np.float64))[:, :2] - np.array([x, y])
        limit = self.inner_radius * scale + margin
        if self.shape == "square":
            c, s = math.cos(yaw), math.sin(yaw)
            local = d @ np.array([[c, -s], [s, c]])  # rows: world -> prop axes
            return np.all(np.abs(local) <= limit, axis=1)
        return np.linalg.norm(d, axis=1) <= limit

    def body(self, pos: tuple[float, float, float] = (0.0, 0.0, 0.0), yaw: float = 0.0) -> str:
        """The ``<body>`` element (free joint or mocap) at a pose; placements change at reset."""
        quat = _yaw_quat_wxyz(yaw)
        if self.movable:
            head = f'<body {attrs(name=self.name, pos=pos, quat=quat)}><freejoint name="{self.name}_free"/>'
        else:
            head = f"<body {attrs(name=self.name, pos=pos, quat=quat, mocap=True)}>"
        return f"{head}{self.body_xml}</body>"


def _yaw_quat_wxyz(yaw: float) -> tuple[float, float, float, float]:
    return (math.cos(yaw / 2.0), 0.0, 0.0, math.sin(yaw / 2.0))


def _quat_wxyz(rotation: Rotation) -> tuple[float, float, float, float]:
    x, y, z, w = rotation.as_quat()
    return (float(w), float(x), float(y), float(z))


def _g(rgba: Rgba, density: float | None = None, **kw: object) -> str:
    base: dict[str, object] = {**PROP_COLLISION, "rgba": rgba, "friction": PROP_FRICTION}
    if density is not None:
        base["density"] = density
    base.update(kw)
    return f"<geom {attrs(**base)}/>"


def _visual(rgba: Rgba, **kw: object) -> str:
    return f"<geom {attrs(**VISUAL_ONLY, rgba=rgba, **kw)}/>"


def _ring_walls(
    radius: float,
    thickness: float,
    height: float,
    segments: int,
    rgba: Rgba,
    z0: float = 0.0,
    tilt: float = 0.0,
) -> str:
    """A ring of box walls (an open cylinder or, tilted outwards, a bowl's flank)."""
    parts = []
    half_h = height / 2.0 / math.cos(tilt)
    r_mid = radius + math.tan(tilt) * height / 2.0
    half_t = math.pi * r_mid / segments * 1.08
    for i in range(segments):
        angle = 2.0 * math.pi * i / segments
        rot = Rotation.from_euler("z", angle) * Rotation.from_euler("y", tilt)
        pos = (r_mid * math.cos(angle), r_mid * math.sin(angle), z0 + height / 2.0)
        parts.append(
            _g(rgba, type="box", size=(thickness / 2.0, half_t, half_h), pos=pos, quat=_quat_wxyz(rot))
        )
    return "".join(parts)


# ----------------------------------------------------------------------------------------------
# Supports and containers (static)
# ----------------------------------------------------------------------------------------------
def pad(name: str, rgba: Rgba, half_size: float = 0.07, height: float = 0.003) -> Prop:
    """A thin square pad (the paper's red pad is 0.3 cm high)."""
    xml = _g(rgba, type="box", size=(half_size, half_size, height / 2.0), pos=(0, 0, height / 2.0))
    return Prop(
        name,
        xml,
        movable=False,
        radius=half_size * 1.2,
        height=height,
        support_z=height,
        rim_z=height,
        inner_radius=half_size,
        shape="square",
    )


def platform(name: str, rgba: Rgba, half_size: float = 0.08, height: float = 0.207) -> Prop:
    """A tall block to place onto (the paper's black platform is 20.7 cm high)."""
    xml = _g(rgba, type="box", size=(half_size, half_size, height / 2.0), pos=(0, 0, height / 2.0))
    return Prop(
        name,
        xml,
        movable=False,
        radius=half_size * 1.3,
        height=height,
        support_z=height,
        rim_z=height,
        inner_radius=half_size,
        shape="square",
    )


def bucket(name: str, rgba: Rgba, radius: float = 0.09, height: float = 0.153) -> Prop:
    """An open cylinder of box walls on a disc floor (the paper's green bucket is 15.3 cm high)."""
    floor = 0.008
    xml = _g(rgba, type="cylinder", size=(radius, floor / 2.0), pos=(0, 0, floor / 2.0))
    xml += _ring_walls(radius, 0.008, height - floor, 20, rgba, z0=floor)
    xml += _visual(
        (rgba[0] * 0.7, rgba[1] * 0.7, rgba[2] * 0.7, 1.0),
        type="cylinder",
        size=(radius - 0.004, 0.0005),
        pos=(0, 0, floor + 0.0005),
    )
    return Prop(
        name,
        xml,
        movable=False,
        radius=radius + 0.03,
        height=height,
        support_z=floor,
        rim_z=height,
        inner_radius=radius - 0.012,
    )


def bowl(name: str, rgba: Rgba, radius: float = 0.085, height: float = 0.06) -> Prop:
    """A flared bowl: a disc floor and a ring of outward-tilted walls."""
    floor = 0.006
    bottom_r = 0.05
    tilt = math.atan2(radius - bottom_r, height - floor)
    xml = _g(rgba, type="cylinder", size=(bottom_r + 0.004, floor / 2.0), pos=(0, 0, floor / 2.0))
    xml += _ring_walls(bottom_r, 0.007, height - floor, 18, rgba, z0=floor, tilt=tilt)
    return Prop(
        name,
        xml,
        movable=False,
        radius=radius + 0.03,
        height=height,
        support_z=floor,
        rim_z=height,
        inner_radius=radius - 0.015,
    )


def plate(name: str, rgba: Rgba, radius: float = 0.1, height: float = 0.014) -> Prop:
    xml = _g(
        rgba, type="cylinder", size=(radius * 0.8, height / 2.0 - 0.002), pos=(0, 0, height / 2.0 - 0.002)
    )
    xml += _ring_walls(radius * 0.85, 0.006, height, 24, rgba, tilt=0.9)
    return Prop(
        name,
        xml,
        movable=False,
        radius=radius + 0.03,
        height=height,
        support_z=height - 0.004,
        rim_z=height,
        inner_radius=radius * 0.85,
    )


def open_box(name: str, rgba: Rgba, half_size: float = 0.085, height: float = 0.09) -> Prop:
    """A square box without a lid (floor + four walls)."""
    t = 0.008
    xml = _g(rgba, type="box", size=(half_size, half_size, t / 2.0), pos=(0, 0, t / 2.0))
    wall_h = (height - t) / 2.0
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        size = (t / 2.0, half_size, wall_h) if sx else (half_size, t / 2.0, wall_h)
        pos = (sx * (half_size - t / 2.0), sy * (half_size - t / 2.0), t + wall_h)
        xml += _g(rgba, type="box", size=size, pos=pos)
    return Prop(
        name,
        xml,
        movable=False,
        radius=half_size * 1.45,
        height=height,
        support_z=t,
        rim_z=height,
        inner_radius=half_size - 0.012,
        shape="square",
    )


def bulky_bottle(name: str, rgba: Rgba, radius: float = 0.05, height: float = 0.2) -> Prop:
    """A big static bottle used as a push target."""
    xml = _g(rgba, type="cylinder", size=(radius, height / 2.0), pos=(0, 0, height / 2.0))
    xml += _g(rgba, type="cylinder", size=(radius * 0.4, 0.02), pos=(0, 0, height + 0.02))
    xml += _visual(
        (0.9, 0.9, 0.9, 1.0), type="cylinder", size=(radius * 0.42, 0.006), pos=(0, 0, height + 0.04)
    )
    return Prop(
        name,
        xml,
        movable=False,
        radius=radius + 0.02,
        height=height + 0.046,
        support_z=height,
        rim_z=height,
        inner_radius=radius,
    )


# ----------------------------------------------------------------------------------------------
# Movable objects
# ----------------------------------------------------------------------------------------------
def bread(name: str = "bread", rgba: Rgba = (0.82, 0.58, 0.30, 1.0)) -> Prop:
    """A small loaf: a box with a rounded capsule crust on top."""
    xml = _g(rgba, 250.0, type="box", size=(0.05, 0.03, 0.017), pos=(0, 0, 0.017))
    xml += _g(
        (rgba[0] * 0.85, rgba[1] * 0.75, rgba[2] * 0.6, 1.0),
        250.0,
        type="capsule",
        size=(0.024, 0.032),
        pos=(0, 0, 0.026),
        euler=(0, math.pi / 2.0, 0),
    )
    return Prop(name, xml, movable=True, radius=0.065, height=0.05, grasp_z=0.03, grasp_width=0.06)


def mango(name: str = "mango", rgba: Rgba = (0.98, 0.68, 0.12, 1.0)) -> Prop:
    xml = _g(rgba, 600.0, type="ellipsoid", size=(0.045, 0.033, 0.031), pos=(0, 0, 0.031))
    xml += _visual((0.35, 0.45, 0.1, 1.0), type="sphere", size=(0.006,), pos=(0.042, 0, 0.036))
    return Prop(name, xml, movable=True, radius=0.06, height=0.062, grasp_z=0.035, grasp_width=0.066)


def orange(name: str = "orange", rgba: Rgba = (1.0, 0.52, 0.05, 1.0)) -> Prop:
    xml = _g(rgba, 600.0, type="sphere", size=(0.036,), pos=(0, 0, 0.036))
    xml += _visual((0.3, 0.4, 0.1, 1.0), type="sphere", size=(0.005,), pos=(0, 0, 0.071))
    return Prop(name, xml, movable=True, radius=0.055, height=0.072, grasp_z=0.04, grasp_width=0.072)


def capybara(name: str = "capybara", rgba: Rgba = (0.55, 0.38, 0.22, 1.0)) -> Prop:
    """A plush capybara: ellipsoid body, head, snout, ears and stubby legs."""
    dark = (rgba[0] * 0.6, rgba[1] * 0.6, rgba[2] * 0.6, 1.0)
    xml = _g(rgba, 200.0, type="ellipsoid", size=(0.05, 0.03, 0.027), pos=(0, 0, 0.035))
    xml += _g(rgba, 200.0, type="ellipsoid", size=(0.024, 0.021, 0.02), pos=(0.048, 0, 0.05))
    xml += _visual(dark, type="ellipsoid", size=(0.012, 0.014, 0.01), pos=(0.07, 0, 0.045))
    for sy in (-1, 1):
        xml += _visual(dark, type="sphere", size=(0.006,), pos=(0.04, sy * 0.014, 0.07))
        for sx in (-1, 1):
            xml += _g(dark, 200.0, type="cylinder", size=(0.008, 0.005), pos=(sx * 0.03, sy * 0.016, 0.005))
    return Prop(name, xml, movable=True, radius=0.07, height=0.072, grasp_z=0.04, grasp_width=0.06)


def banana(name: str = "banana", rgba: Rgba = (0.98, 0.86, 0.22, 1.0)) -> Prop:
    """Three capsules in an arc, with brown tips."""
    r = 0.016
    xml = _g(rgba, 500.0, type="capsule", fromto=(-0.03, 0, r, 0.03, 0, r), size=(r,))
    xml += _g(rgba, 500.0, type="capsule", fromto=(-0.03, 0, r, -0.066, 0.026, r + 0.006), size=(r * 0.9,))
    xml += _g(rgba, 500.0, type="capsule", fromto=(0.03, 0, r, 0.066, 0.026, r + 0.006), size=(r * 0.9,))
    for sx in (-1, 1):
        xml += _visual(
            (0.35, 0.25, 0.1, 1.0), type="sphere", size=(0.007,), pos=(sx * 0.075, 0.032, r + 0.008)
        )
    return Prop(name, xml, movable=True, radius=0.08, height=0.038, grasp_z=0.02, grasp_width=0.032)


def toy_bear(name: str = "toy_bear", rgba: Rgba = (0.68, 0.47, 0.27, 1.0)) -> Prop:
    """A sitting plush bear made of spheres and capsules (heavy seat, light head: it stays upright).

    Only the body, head and seat collide; the limbs are visual (no fingers hooking behind them)."""
    light = (min(1.0, rgba[0] * 1.3), min(1.0, rgba[1] * 1.3), min(1.0, rgba[2] * 1.3), 1.0)
    xml = _g(rgba, 300.0, type="sphere", size=(0.034,), pos=(0, 0, 0.034))
    xml += _g(rgba, 40.0, type="sphere", size=(0.026,), pos=(0.004, 0, 0.088))
    xml += _visual(light, type="sphere", size=(0.011,), pos=(0.026, 0, 0.083))
    for sy in (-1, 1):
        xml += _visual(rgba, type="sphere", size=(0.01,), pos=(0.004, sy * 0.019, 0.11))
        xml += _visual(
            rgba, type="capsule", size=(0.01,), fromto=(0.0, sy * 0.03, 0.05, 0.02, sy * 0.04, 0.03)
        )
        xml += _visual(
            rgba, type="capsule", size=(0.011,), fromto=(0.01, sy * 0.018, 0.011, 0.04, sy * 0.02, 0.011)
        )
    xml += _g(rgba, 300.0, type="sphere", size=(0.012,), pos=(-0.026, 0, 0.012))
    return Prop(name, xml, movable=True, radius=0.06, height=0.12, grasp_z=0.05, grasp_width=0.068)


def toy_panda(name: str = "toy_panda") -> Prop:
    white, black = (0.95, 0.95, 0.95, 1.0), (0.08, 0.08, 0.08, 1.0)
    xml = _g(white, 300.0, type="sphere", size=(0.032,), pos=(0, 0, 0.032))
    xml += _g(white, 40.0, type="sphere", size=(0.025,), pos=(0.004, 0, 0.084))
    for sy in (-1, 1):
        xml += _visual(black, type="sphere", size=(0.009,), pos=(0, sy * 0.018, 0.104))
        xml += _visual(black, type="sphere", size=(0.007,), pos=(0.02, sy * 0.01, 0.088))
        xml += _visual(
            black, type="capsule", size=(0.01,), fromto=(0.0, sy * 0.028, 0.048, 0.018, sy * 0.036, 0.028)
        )
        xml += _visual(
            black, type="capsule", size=(0.011,), fromto=(0.01, sy * 0.017, 0.01, 0.038, sy * 0.02, 0.01)
        )
    xml += _g(white, 300.0, type="sphere", size=(0.012,), pos=(-0.024, 0, 0.012))
    return Prop(name, xml, movable=True, radius=0.06, height=0.114, grasp_z=0.05, grasp_width=0.064)


def chilli(name: str = "chilli", rgba: Rgba = (0.85, 0.06, 0.05, 1.0)) -> Prop:
    """A plump chilli pepper: a slightly bent capsule with a green stem."""
    r = 0.016
    xml = _g(rgba, 500.0, type="capsule", size=(r,), fromto=(-0.045, 0, r, 0.03, 0.004, r))
    xml += _g(rgba, 500.0, type="capsule", size=(r * 0.7,), fromto=(-0.045, 0, r, -0.065, -0.008, r * 0.8))
    xml += _g(
        (0.2, 0.55, 0.15, 1.0),
        500.0,
        type="capsule",
        size=(0.005,),
        fromto=(0.03, 0.004, r + 0.002, 0.05, 0.006, r + 0.01),
    )
    return Prop(name, xml, movable=True, radius=0.07, height=2 * r, grasp_z=r + 0.004, grasp_width=2 * r)


def cucumber(name: str = "cucumber", rgba: Rgba = (0.18, 0.48, 0.14, 1.0)) -> Prop:
    xml = _g(rgba, 600.0, type="capsule", size=(0.02,), fromto=(-0.065, 0, 0.02, 0.065, 0, 0.02))
    return Prop(name, xml, movable=True, radius=0.08, height=0.04, grasp_z=0.024, grasp_width=0.04)


def cube(name: str = "cube", rgba: Rgba = (1.0, 0.5, 0.05, 1.0), half: float = 0.025) -> Prop:
    """A smooth plastic cube (low friction, so a push slides it rather than tipping it over)."""
    xml = _g(rgba, 300.0, type="box", size=(half, half, half), pos=(0, 0, half), friction=(0.5, 0.01, 0.001))
    return Prop(
        name, xml, movable=True, radius=half * 2.0, height=2 * half, grasp_z=half, grasp_width=2 * half
    )


def dice(name: str = "dice", rgba: Rgba = (0.85, 0.08, 0.08, 1.0), half: float = 0.03) -> Prop:
    """A large foam die with white pips (visual only)."""
    xml = _g(rgba, 120.0, type="box", size=(half, half, half), pos=(0, 0, half))
    pip = (0.97, 0.97, 0.97, 1.0)
    xml += _visual(pip, type="cylinder", size=(0.006, 0.0008), pos=(0, 0, 2 * half))
    for s in (-1, 1):
        xml += _visual(
            pip,
            type="cylinder",
            size=(0.005, 0.0008),
            pos=(half, s * 0.012, half + s * 0.012),
            euler=(0, math.pi / 2, 0),
        )
        xml += _visual(
            pip,
            type="cylinder",
            size=(0.005, 0.0008),
            pos=(-half, s * 0.012, half - s * 0.012),
            euler=(0, math.pi / 2, 0),
        )
    return Prop(
        name, xml, movable=True, radius=half * 2.2, height=2 * half, grasp_z=half, grasp_width=2 * half
    )


def black_bottle(name: str = "black_bottle", rgba: Rgba = (0.08, 0.08, 0.1, 1.0)) -> Prop:
    """A light, slim bottle that can be grasped, dropped or pushed over."""
    xml = _g(rgba, 250.0, type="cylinder", size=(0.03, 0.07), pos=(0, 0, 0.07))
    xml += _g(rgba, 250.0, type="cylinder", size=(0.014, 0.025), pos=(0, 0, 0.165))
    xml += _visual((0.75, 0.1, 0.1, 1.0), type="cylinder", size=(0.031, 0.02), pos=(0, 0, 0.08))
    return Prop(
        name,
        xml,
        movable=True,
        radius=0.055,
        height=0.19,
        grasp_z=0.08,
        grasp_width=0.06,
        points={"top": (0.0, 0.0, 0.19)},
    )


def towel(name: str = "towel", rgba: Rgba = (0.2, 0.4, 0.85, 1.0)) -> Prop:
    xml = _g(
        rgba, 200.0, type="box", size=(0.07, 0.05, 0.006), pos=(0, 0, 0.006), friction=(1.2, 0.01, 0.001)
    )
    return Prop(name, xml, movable=True, radius=0.09, height=0.012, grasp_z=0.01, grasp_width=0.1)


# ----------------------------------------------------------------------------------------------
# Articulated props (static bases)
# ----------------------------------------------------------------------------------------------
def mouse(name: str = "mouse", rgba: Rgba = (0.95, 0.58, 0.72, 1.0)) -> Prop:
    """A computer mouse whose top shell slides down 6 mm against a spring when pressed."""
    shell = f"<body {attrs(name=f'{name}_button', pos=(0, 0, 0))}>"
    shell += (
        f"<joint {attrs(name=f'{name}_press', type='slide', axis=(0, 0, 1), range=(-0.006, 0.0))} "
        f'limited="true" {attrs(stiffness=300.0, springref=0.0, damping=2.0)}/>'
    )
    shell += _g(rgba, 150.0, type="ellipsoid", size=(0.05, 0.03, 0.016), pos=(0, 0, 0.018))
    shell += _visual((0.3, 0.3, 0.3, 1.0), type="box", size=(0.012, 0.0012, 0.001), pos=(0.03, 0, 0.0335))
    shell += "</body>"
    xml = _g(
        (rgba[0] * 0.8, rgba[1] * 0.8, rgba[2] * 0.8, 1.0),
        type="box",
        size=(0.045, 0.026, 0.004),
        pos=(0, 0, 0.004),
    )
    xml += shell
    return Prop(
        name,
        xml,
        movable=False,
        radius=0.07,
        height=0.034,
        joints=(f"{name}_press",),
        points={"press": (0.025, 0.0, 0.033)},
    )


def stapler(name: str = "stapler", rgba: Rgba = (0.12, 0.12, 0.14, 1.0)) -> Prop:
    """A stapler: a base with an arm hinged at its far end (+x), held open by a spring."""
    arm_rgba = (0.75, 0.1, 0.1, 1.0)
    arm = f"<body {attrs(name=f'{name}_arm', pos=(0.065, 0, 0.024))}>"
    arm += (
        f"<joint {attrs(name=f'{name}_hinge', type='hinge', axis=(0, 1, 0), range=(0.0, 0.3))} "
        f'limited="true" {attrs(stiffness=1.2, springref=0.32, damping=0.05)}/>'
    )
    arm += _g(arm_rgba, 400.0, type="box", size=(0.07, 0.017, 0.009), pos=(-0.07, 0, 0.009))
    arm += _g(
        (0.6, 0.6, 0.62, 1.0),
        400.0,
        type="cylinder",
        size=(0.012, 0.018),
        pos=(0, 0, 0.006),
        euler=(math.pi / 2, 0, 0),
    )
    arm += "</body>"
    xml = _g(rgba, type="box", size=(0.08, 0.022, 0.008), pos=(0, 0, 0.008))
    xml += _g(rgba, type="box", size=(0.012, 0.018, 0.008), pos=(0.065, 0, 0.02))
    xml += arm
    return Prop(
        name,
        xml,
        movable=False,
        radius=0.1,
        height=0.06,
        joints=(f"{name}_hinge",),
        points={"press": (-0.045, 0.0, 0.05)},
    )


LAPTOP_OPEN_ANGLE = 1.75  # rad (about 100 degrees), the lid's starting angle


def laptop(name: str = "laptop", rgba: Rgba = (0.76, 0.77, 0.8, 1.0)) -> Prop:
    """A laptop facing the user (-x): base on the table, lid hinged at the far edge (+x)."""
    half_x, half_y = 0.11, 0.15
    lid = f"<body {attrs(name=f'{name}_lid', pos=(half_x, 0, 0.016))}>"
    lid += (
        f"<joint {attrs(name=f'{name}_hinge', type='hinge', axis=(0, 1, 0), range=(0.0, 1.9))} "
        f'limited="true" {attrs(damping=0.3, frictionloss=0.25, ref=0.0)}/>'
    )
    lid += _g(rgba, 400.0, type="box", size=(half_x, half_y, 0.004), pos=(-half_x, 0, 0.004))
    lid += _visual(
        (0.05, 0.07, 0.12, 1.0),
        type="box",
        size=(half_x * 0.88, half_y * 0.9, 0.0005),
        pos=(-half_x, 0, -0.0002),
    )
    lid += "</body>"
    xml = _g(rgba, type="box", size=(half_x, half_y, 0.008), pos=(0, 0, 0.008))
    xml += _visual(
        (0.15, 0.15, 0.17, 1.0),
        type="box",
        size=(half_x * 0.55, half_y * 0.85, 0.0005),
        pos=(0.02, 0, 0.0162),
    )
    xml += _visual((0.55, 0.56, 0.6, 1.0), type="box", size=(0.02, 0.035, 0.0005), pos=(-0.075, 0, 0.0162))
    xml += lid
    return Prop(
        name,
        xml,
        movable=False,
        radius=0.2,
        height=0.25,
        joints=(f"{name}_hinge",),
        points={"lid_edge": (-0.1, 0.0, 0.0)},
    )


def power_strip(name: str = "power_strip", rgba: Rgba = (0.55, 0.56, 0.58, 1.0)) -> Prop:
    """A power strip whose first socket (at +x) holds the charger between four low walls."""
    xml = _g(rgba, type="box", size=(0.1, 0.032, 0.012), pos=(0, 0, 0.012))
    sx = 0.055
    for dx, dy, size in (
        (0.026, 0, (0.003, 0.026, 0.008)),
        (-0.026, 0, (0.003, 0.026, 0.008)),
        (0, 0.026, (0.026, 0.003, 0.008)),
        (0, -0.026, (0.026, 0.003, 0.008)),
    ):
        xml += _g(rgba, type="box", size=size, pos=(sx + dx, dy, 0.032))
    for k in range(2):
        xml += _visual(
            (0.1, 0.1, 0.1, 1.0), type="cylinder", size=(0.012, 0.0005), pos=(-0.005 - 0.05 * k, 0, 0.0245)
        )
    return Prop(name, xml, movable=False, radius=0.12, height=0.04, points={"socket": (sx, 0.0, 0.024)})


def charger(name: str = "charger", rgba: Rgba = (0.96, 0.96, 0.95, 1.0)) -> Prop:
    xml = _g(rgba, 500.0, type="box", size=(0.022, 0.022, 0.022), pos=(0, 0, 0.022))
    xml += _visual((0.7, 0.7, 0.7, 1.0), type="cylinder", size=(0.005, 0.0005), pos=(0, 0, 0.0445))
    return Prop(name, xml, movable=True, radius=0.05, height=0.044, grasp_z=0.03, grasp_width=0.044)


# ----------------------------------------------------------------------------------------------
# Lids, cloth and liquids (only the tasks that need them put these in a world)
# ----------------------------------------------------------------------------------------------
VERTEX_AXES = ("x", "y", "z")
BOX_LID_RANGE = (0.0, 2.0)  # rad: closed on the walls .. fallen open past vertical onto its stop


def lidded_box(name: str, rgba: Rgba, half_size: float = 0.07, height: float = 0.08) -> Prop:
    """A square box with a cap-style lid hinged along its far top edge (+x) and a pull tab
    overhanging the front (-x) edge: lifting the tab swings the lid up and back. Joint
    ``<name>_lid`` is 0 when closed; the lid is a child of the box, so MuJoCo never collides it
    with the walls (the joint's lower limit holds it shut)."""
    t = 0.008
    xml = _g(rgba, type="box", size=(half_size, half_size, t / 2.0), pos=(0, 0, t / 2.0))
    wall_h = (height - t) / 2.0
    for sx, sy in ((1, 0), (-1, 0), (0, 1), (0, -1)):
        size = (t / 2.0, half_size, wall_h) if sx else (half_size, t / 2.0, wall_h)
        pos = (sx * (half_size - t / 2.0), sy * (half_size - t / 2.0), t + wall_h)
        xml += _g(rgba, type="box", size=size, pos=pos)
    lid = f"<body {attrs(name=f'{name}_lid_body', pos=(half_size, 0, height))}>"
    lid += (
        f"<joint {attrs(name=f'{name}_lid', type='hinge', axis=(0, 1, 0), range=BOX_LID_RANGE)} "
        f'limited="true" {attrs(damping=0.05, frictionloss=0.005)}/>'
    )
    lid += _g(
        rgba,
        300.0,
        type="box",
        size=(half_size + 0.004, half_size + 0.004, 0.004),
        pos=(-half_size, 0, 0.004),
    )
    tab_rgba = (rgba[0] * 0.8, rgba[1] * 0.8, rgba[2] * 0.8, 1.0)
    lid += _g(tab_rgba, 300.0, type="box", size=(0.015, 0.025, 0.002), pos=(-2 * half_size - 0.012, 0, 0.002))
    lid += "</body>"
    xml += lid
    return Prop(
        name,
        xml,
        movable=False,
        radius=half_size * 1.45,
        height=height + 0.008,
        support_z=t,
        rim_z=height,
        inner_radius=half_size - 0.012,
        joints=(f"{name}_lid",),
        shape="square",
        # the hinge line's centre and the pull tab's middle (box frame, lid closed)
        points={"hinge": (half_size, 0.0, height), "tab": (-half_size - 0.019, 0.0, height + 0.002)},
    )


def grid_vertices(count: tuple[int, int], spacing: float, z: float) -> np.ndarray:
    """(n, 3) rest positions of a ``flexcomp`` grid's vertices in its body frame, in MuJoCo's vertex
    order (the index runs fastest along y)."""
    nx, ny = count
    return np.array(
        [
            ((ix - (nx - 1) / 2.0) * spacing, (iy - (ny - 1) / 2.0) * spacing, z)
            for ix in range(nx)
            for iy in range(ny)
        ]
    )


CLOTH_COUNT = (7, 5)
CLOTH_SPACING = 0.03
CLOTH_RADIUS = 0.004
# Light (a dish towel, 15 g): friction from the pressing hand must drag the whole cloth over the table.
CLOTH_MASS = 0.015


def cloth(
    name: str, rgba: Rgba, count: tuple[int, int] = CLOTH_COUNT, spacing: float = CLOTH_SPACING
) -> Prop:
    """A towel: MuJoCo's own 2-D flex (``flexcomp`` grid, one vertex body with 3 slide joints per
    node, edges held by equality constraints: inextensible but free to bend and fold). The body is
    static and only places the cloth at reset; each vertex coordinate is a prop joint
    ``"<name>_<i>:<axis>"`` (offset from its rest position, in the prop frame)."""
    nx, ny = count
    xml = (
        f"<flexcomp {attrs(name=name, type='grid', count=(nx, ny, 1), spacing=(spacing, spacing, spacing))} "
        f"{attrs(pos=(0, 0, CLOTH_RADIUS + 0.001), radius=CLOTH_RADIUS, dim=2, mass=CLOTH_MASS, rgba=rgba)}>"
        f'<contact {attrs(condim=3, solref=(0.01, 1.0), friction=PROP_FRICTION)} selfcollide="none"/>'
        f"<edge {attrs(equality=True, damping=0.01)}/>"
        "</flexcomp>"
    )
    n = nx * ny
    return Prop(
        name,
        xml,
        movable=False,
        radius=0.5 * math.hypot(nx - 1, ny - 1) * spacing + 0.02,
        height=2 * CLOTH_RADIUS,
        joints=tuple(f"{name}_{i}:{a}" for i in range(n) for a in VERTEX_AXES),
        shape="square",
        inner_radius=0.5 * (min(nx, ny) - 1) * spacing,
    )


def cloth_rest(count: tuple[int, int] = CLOTH_COUNT, spacing: float = CLOTH_SPACING) -> np.ndarray:
    """Rest vertex positions of :func:`cloth` in its prop frame."""
    return grid_vertices(count, spacing, CLOTH_RADIUS + 0.001)


PARTICLE_RADIUS = 0.007


def particle_rest(
    layers: int = 3, per_side: int = 2, pitch: float = 0.017, floor: float = 0.006
) -> np.ndarray:
    """Rest positions of the liquid particles: a small square stack inside a vessel's walls."""
    off = (np.arange(per_side) - (per_side - 1) / 2.0) * pitch
    return np.array(
        [(x, y, floor + PARTICLE_RADIUS + 0.001 + k * pitch) for k in range(layers) for x in off for y in off]
    )


def liquid(name: str, rgba: Rgba, rest: np.ndarray) -> Prop:
    """A liquid **approximated** by a few rigid spheres (``particle_rest``), each a body with three
    slide joints under a static parent placed where the vessel stands at reset: gravity, the
    vessel's walls and the target's walls decide where they go. A pour is scored by counting the
    spheres that end in the target; no fluid dynamics (no splashing, viscosity or surface)."""
    xml = ""
    for i, p in enumerate(np.asarray(rest)):
        xml += f"<body {attrs(name=f'{name}_{i}', pos=p)}>"
        for axis in np.eye(3):
            xml += f"<joint {attrs(type='slide', axis=axis, damping=0.0005)}/>"
        xml += _g(
            rgba, 1000.0, type="sphere", size=(PARTICLE_RADIUS,), friction=(0.3, 0.005, 0.0001), condim=3
        )
        xml += "</body>"
    return Prop(
        name,
        xml,
        movable=False,
        radius=0.02,
        height=0.1,
        joints=tuple(f"{name}_{i}:{a}" for i in range(len(rest)) for a in VERTEX_AXES),
    )


def vessel(
    name: str, rgba: Rgba, radius: float = 0.034, height: float = 0.16, grasp_z: float = 0.055
) -> Prop:
    """A graspable open-topped bottle / can: a floor and a ring of walls (particles pour out of the
    top when tipped). It is grasped low (``grasp_z``) so that the hand leaves the mouth free."""
    floor = 0.006
    xml = _g(rgba, 400.0, type="cylinder", size=(radius, floor / 2.0), pos=(0, 0, floor / 2.0))
    xml += _ring_walls(radius - 0.002, 0.004, height - floor, 14, rgba, z0=floor)
    return Prop(
        name,
        xml,
        movable=True,
        radius=radius + 0.025,
        height=height,
        grasp_z=grasp_z,
        grasp_width=2 * radius,
        points={"mouth": (0.0, 0.0, height)},
    )


def pan(name: str, rgba: Rgba, radius: float = 0.1, height: float = 0.035) -> Prop:
    """A shallow round pan (static): a disc floor and a low ring wall."""
    floor = 0.005
    xml = _g(rgba, type="cylinder", size=(radius, floor / 2.0), pos=(0, 0, floor / 2.0))
    xml += _ring_walls(radius, 0.006, height - floor, 24, rgba, z0=floor)
    return Prop(
        name,
        xml,
        movable=False,
        radius=radius + 0.03,
        height=height,
        support_z=floor,
        rim_z=height,
        inner_radius=radius - 0.005,
    )


# ----------------------------------------------------------------------------------------------
# Distractors
# ----------------------------------------------------------------------------------------------
def distractor(kind: str, name: str, rgba: Rgba) -> Prop:
    """Generic clutter: a cup, a book, a tape roll, a pen, a sponge."""
    if kind == "cup":
        xml = _g(rgba, type="cylinder", size=(0.035, 0.004), pos=(0, 0, 0.004))
        xml += _ring_walls(0.035, 0.005, 0.09, 14, rgba)
        return Prop(name, xml, movable=False, radius=0.06, height=0.09)
    if kind == "book":
        xml = _g(rgba, type="box", size=(0.075, 0.055, 0.012), pos=(0, 0, 0.012))
        xml += _visual(
            (0.95, 0.93, 0.88, 1.0), type="box", size=(0.073, 0.0535, 0.0105), pos=(0.003, 0, 0.012)
        )
        return Prop(name, xml, movable=False, radius=0.1, height=0.024)
    if kind == "tape":
        xml = _ring_walls(0.03, 0.015, 0.025, 12, rgba)
        return Prop(name, xml, movable=False, radius=0.05, height=0.025)
    if kind == "pen":
        xml = _g(rgba, type="capsule", size=(0.005,), fromto=(-0.07, 0, 0.005, 0.07, 0, 0.005))
        return Prop(name, xml, movable=False, radius=0.08, height=0.01)
    if kind == "sponge":
        xml = _g(rgba, type="box", size=(0.045, 0.03, 0.015), pos=(0, 0, 0.015))
        xml += _visual((0.2, 0.55, 0.25, 1.0), type="box", size=(0.045, 0.03, 0.003), pos=(0, 0, 0.033))
        return Prop(name, xml, movable=False, radius=0.06, height=0.036)
    raise ValueError(f"unknown distractor kind {kind!r}")


DISTRACTOR_KINDS: tuple[str, ...] = ("cup", "book", "tape", "pen", "sponge")


def yaw_quat_wxyz(yaw: float) -> np.ndarray:
    return np.asarray(_yaw_quat_wxyz(yaw))


__all__ = ["DISTRACTOR_KINDS", "Prop", "num", "vec"]
