"""URDF models (for pinocchio) generated from the same tree as the MJCF.

Mimic joints carry ``<mimic joint=... multiplier=... offset=...>``; load with
``pinocchio.buildModelFromXML(urdf, mimic=True)`` to fold them (hand: nq = nv = 6). Frame links
(flange, hand base in the arm-only model, fingertips) hang on fixed joints named
``<link>_fixed`` so that every frame name is unique in pinocchio. Visual geometry is given as
cylinders/spheres/boxes for viewers; pinocchio's kinematics ignore it.
"""

from __future__ import annotations

import math

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.mjcf_xml import exact_num as _f
from motiontrans.mjcf_xml import exact_vec as _v
from motiontrans.robots.portable import norm
from motiontrans.robots.tree import (
    Link,
    RobotTree,
    Shape,
    franka_inspire_tree,
    franka_tree,
    inspire_hand_tree,
)


def _rpy(R: FloatArray) -> FloatArray:
    """URDF rpy (fixed-axis x, y, z: R = Rz(yaw) Ry(pitch) Rx(roll))."""
    if np.allclose(R, np.eye(3), atol=0.0, rtol=0.0):
        return np.zeros(3)
    if abs(R[2, 0]) < 1.0 - 1e-12:
        pitch = math.asin(-R[2, 0])
        return np.array([math.atan2(R[2, 1], R[2, 2]), pitch, math.atan2(R[1, 0], R[0, 0])])
    # Gimbal lock (pitch = +-pi/2): put everything into roll, yaw = 0.
    return np.array([math.atan2(-R[1, 2], R[1, 1]), math.copysign(math.pi / 2, -R[2, 0]), 0.0])


def _origin(R: FloatArray, p) -> str:
    return f'<origin xyz="{_v(p)}" rpy="{_v(_rpy(R))}"/>'


def _visual(s: Shape) -> list[str]:
    rgba = _v(s.rgba)
    if s.kind == "box":
        geometry = f'<box size="{_v(2.0 * np.array(s.p1))}"/>'
        return [
            f"<visual>{_origin(np.eye(3), s.p0)}<geometry>{geometry}</geometry>"
            f'<material name=""><color rgba="{rgba}"/></material></visual>'
        ]
    a, b = np.array(s.p0), np.array(s.p1)
    d = b - a
    length = norm(d)
    z = d / length
    # Any rotation taking +z onto the segment direction.
    R = Rotation.align_vectors([z], [[0.0, 0.0, 1.0]])[0].as_matrix()
    out = [
        f"<visual>{_origin(R, (a + b) / 2)}<geometry>"
        f'<cylinder radius="{_f(s.radius)}" length="{_f(length)}"/></geometry>'
        f'<material name=""><color rgba="{rgba}"/></material></visual>'
    ]
    if s.kind == "capsule":
        for end in (a, b):
            out.append(
                f"<visual>{_origin(np.eye(3), end)}<geometry>"
                f'<sphere radius="{_f(s.radius)}"/></geometry>'
                f'<material name=""><color rgba="{rgba}"/></material></visual>'
            )
    return out


def _link(link: Link) -> str:
    parts = [f'  <link name="{link.name}">']
    if link.mass > 0:
        com, inertia = link.inertial()
        parts.append(
            f'    <inertial><origin xyz="{_v(com)}" rpy="0 0 0"/><mass value="{_f(link.mass)}"/>'
            f'<inertia ixx="{_f(inertia[0, 0])}" ixy="{_f(inertia[0, 1])}" ixz="{_f(inertia[0, 2])}" '
            f'iyy="{_f(inertia[1, 1])}" iyz="{_f(inertia[1, 2])}" izz="{_f(inertia[2, 2])}"/></inertial>'
        )
    for s in link.shapes:
        parts.extend("    " + v for v in _visual(s))
    parts.append("  </link>")
    return "\n".join(parts)


def _joint(link: Link) -> str:
    R = np.array(link.rot)
    origin = _origin(R, link.pos)
    if link.joint is None:
        return (
            f'  <joint name="{link.name}_fixed" type="fixed"><parent link="{link.parent}"/>'
            f'<child link="{link.name}"/>{origin}</joint>'
        )
    j = link.joint
    mimic = ""
    if j.mimic is not None:
        mimic = (
            f'<mimic joint="{j.mimic.joint}" multiplier="{_f(j.mimic.multiplier)}" '
            f'offset="{_f(j.mimic.offset)}"/>'
        )
    return (
        f'  <joint name="{j.name}" type="revolute"><parent link="{link.parent}"/><child link="{link.name}"/>'
        f'{origin}<axis xyz="{_v(j.axis)}"/>'
        f'<limit lower="{_f(j.lower)}" upper="{_f(j.upper)}" effort="{_f(j.effort)}" '
        f'velocity="{_f(j.velocity)}"/>'
        f'<dynamics damping="{_f(j.damping)}"/>{mimic}</joint>'
    )


def tree_urdf(tree: RobotTree) -> str:
    """URDF text of any robot tree."""
    body = []
    for link in tree.links:
        body.append(_link(link))
        if link.parent is not None:
            body.append(_joint(link))
    return f'<?xml version="1.0"?>\n<robot name="{tree.name}">\n' + "\n".join(body) + "\n</robot>\n"


def franka_inspire_urdf() -> str:
    """Arm + hand (7 + 6 actuated + 6 mimic joints)."""
    return tree_urdf(franka_inspire_tree())


def franka_urdf() -> str:
    """Arm only, with ``panda_flange`` and ``hand_base`` frames (the IK model)."""
    return tree_urdf(franka_tree())


def inspire_hand_urdf() -> str:
    """Hand alone, rooted at ``hand_base`` (6 actuated + 6 mimic joints)."""
    return tree_urdf(inspire_hand_tree())
