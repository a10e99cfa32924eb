"""MJCF (MuJoCo) models of the arm + hand and of the hand alone, generated from ``params``.

What the models contain:

- bodies named like the tree links (``panda_link0..7``, ``hand_base``, ``hand_index_proximal_link``,
  ...); joints ``panda_joint1..7``, ``hand_<finger>_proximal``, ``hand_<finger>_intermediate``,
  ``hand_thumb_proximal_yaw``, ``hand_thumb_proximal_pitch``, ``hand_thumb_intermediate``,
  ``hand_thumb_distal``;
- sites ``panda_flange``, ``hand_base`` and ``hand_<thumb|index|middle|ring|pinky>_tip``;
- position servos named like the joint they drive (7 arm joints, 6 actuated hand joints), control
  in joint radians, ranges = joint limits;
- mimic joints as ``<equality><joint joint1=mimic joint2=actuated polycoef="offset mult 0 0 0">``
  named ``mimic_<joint>``;
- gravity compensation on every moving body; no defaults, assets or keyframes, so a fragment can be
  pasted into any scene without clashing.

Contacts: every robot geom has ``contype=2 conaffinity=1``. Two robot geoms never collide
(2 & 1 = 0 both ways) while the robot and an ordinary scene geom (MuJoCo's default contype =
conaffinity = 1) do. A scene geom that must not touch the robot needs ``contype & 1 == 0`` and
``conaffinity & 2 == 0`` (e.g. ``contype=4 conaffinity=1``). Hand geoms use ``condim=4`` and
``params.FINGER_FRICTION``.

Putting the robot into a scene (``motiontrans.sim`` scene builder):

1. MjSpec (preferred): ``attach_franka_inspire(scene_spec, T_world_base, prefix="")`` adds a frame
   at the base pose to the scene's worldbody and attaches the robot there, actuators and
   equalities included. With a prefix (``"left_"``) every name gets it (bodies, joints, sites,
   actuators, equalities). ``attach_inspire_hand`` does the same for the hand alone.
2. Strings: ``franka_inspire_fragments(T_world_base)`` returns the ``<worldbody>`` body XML, the
   ``<actuator>`` and ``<equality>`` children; paste them into the scene's sections. The
   fragments need ``<compiler angle="radian"/>`` (joint ranges are radians) and
   ``autolimits="true"`` (the default).

``set_robot_home(model, data)`` / ``set_hand_q(...)`` write a consistent state (mimic joints
included) and the matching servo targets.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.mjcf_xml import ROBOT_CONAFFINITY, ROBOT_CONTYPE, MjcfFragments
from motiontrans.mjcf_xml import exact_num as _f
from motiontrans.mjcf_xml import exact_vec as _v
from motiontrans.robots import params as P
from motiontrans.robots.portable import matmul
from motiontrans.robots.tree import Link, RobotTree, franka_inspire_tree, inspire_hand_tree

TIMESTEP = 0.002
# Mimic equality softness: stiff enough that the mimic error stays ~1e-3 rad under load.
MIMIC_SOLREF = (0.005, 1.0)
HAND_WELD_SOLREF = (0.01, 1.0)

FloatingMode = Literal["fixed", "free", "mocap"]


def _quat_wxyz(R: FloatArray) -> FloatArray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    q = np.array([w, x, y, z])
    return q if q[0] >= 0 else -q


def _pose_attrs(R: FloatArray, p: FloatArray) -> str:
    attrs = f'pos="{_v(p)}"'
    if not np.allclose(R, np.eye(3), atol=0.0, rtol=0.0):
        attrs += f' quat="{_v(_quat_wxyz(R))}"'
    return attrs


class _Writer:
    def __init__(self, tree: RobotTree, prefix: str) -> None:
        self.tree = tree
        self.p = prefix
        self.actuators: list[str] = []
        self.equalities: list[str] = []

    def body(self, link: Link, R: FloatArray, pos: FloatArray, indent: str, root_extra: str = "") -> str:
        n = self.p
        lines = [f'{indent}<body name="{n}{link.name}" {_pose_attrs(R, pos)} gravcomp="1">']
        inner = indent + "  "
        if root_extra:
            lines.append(root_extra)
        com, inertia = link.inertial()
        full = (inertia[0, 0], inertia[1, 1], inertia[2, 2], inertia[0, 1], inertia[0, 2], inertia[1, 2])
        lines.append(f'{inner}<inertial pos="{_v(com)}" mass="{_f(link.mass)}" fullinertia="{_v(full)}"/>')
        if link.joint is not None:
            j = link.joint
            attrs = (
                f'name="{n}{j.name}" type="hinge" axis="{_v(j.axis)}" damping="{_f(j.damping)}" '
                f'armature="{_f(j.armature)}"'
            )
            # Mimic joints are held by their equality; a limit there could fight it.
            attrs += f' range="{_f(j.lower)} {_f(j.upper)}"' if j.actuated else ' limited="false"'
            lines.append(f"{inner}<joint {attrs}/>")
            self._joint_extras(link)
        for k, s in enumerate(link.shapes):
            lines.append(f"{inner}{self._geom(link.name, k, s)}")
        if link.site:
            lines.append(f'{inner}<site name="{n}{link.name}" pos="0 0 0" size="0.005" rgba="0 0.8 0 0.5"/>')
        lines.extend(self._children(link.name, np.eye(3), np.zeros(3), inner))
        lines.append(f"{indent}</body>")
        return "\n".join(line for line in lines if line)

    def _children(self, name: str, R_acc: FloatArray, p_acc: FloatArray, indent: str) -> list[str]:
        """Bodies/sites of the children of ``name``; frame links become sites and their own
        children are placed with the composed transform."""
        out = []
        for child in self.tree.children(name):
            R_c = np.array(child.rot)
            R = matmul(R_acc, R_c)
            p = p_acc + matmul(R_acc, np.array(child.pos))
            if child.is_frame:
                out.append(
                    f'{indent}<site name="{self.p}{child.name}" {_pose_attrs(R, p)} size="0.006" '
                    'rgba="0.9 0.1 0.1 0.6" group="3"/>'
                )
                out.extend(self._children(child.name, R, p, indent))
            else:
                out.append(self.body(child, R, p, indent))
        return out

    def _geom(self, link_name: str, k: int, s) -> str:
        if s.kind == "box":
            shape = f'type="box" pos="{_v(s.p0)}" size="{_v(s.p1)}"'
        else:
            shape = f'type="{s.kind}" fromto="{_v(s.p0)} {_v(s.p1)}" size="{_f(s.radius)}"'
        contact = f'contype="{ROBOT_CONTYPE}" conaffinity="{ROBOT_CONAFFINITY}"'
        if s.friction is not None:
            contact += f' condim="4" friction="{_v(s.friction)}"'
        return f'<geom name="{self.p}{link_name}_geom{k}" {shape} {contact} rgba="{_v(s.rgba)}" group="0"/>'

    def _joint_extras(self, link: Link) -> None:
        j = link.joint
        assert j is not None
        n = self.p
        if j.mimic is None:
            self.actuators.append(
                f'<position name="{n}{j.name}" joint="{n}{j.name}" kp="{_f(j.kp)}" kv="{_f(j.kv)}" '
                f'ctrlrange="{_f(j.lower)} {_f(j.upper)}" forcerange="{_f(-j.effort)} {_f(j.effort)}"/>'
            )
        else:
            m = j.mimic
            self.equalities.append(
                f'<joint name="{n}mimic_{j.name}" joint1="{n}{j.name}" joint2="{n}{m.joint}" '
                f'polycoef="{_f(m.offset)} {_f(m.multiplier)} 0 0 0" solref="{_v(MIMIC_SOLREF)}"/>'
            )


def _pose_split(T_world_base: ArrayLike | None) -> tuple[FloatArray, FloatArray]:
    T = np.eye(4) if T_world_base is None else np.asarray(T_world_base, dtype=np.float64)
    if T.shape != (4, 4):
        raise ValueError(f"base pose must be 4x4, got {T.shape}")
    return T[:3, :3], T[:3, 3]


def _fragments(
    tree: RobotTree, T_world_base, prefix: str, indent: str, root_extra: str = ""
) -> MjcfFragments:
    R, p = _pose_split(T_world_base)
    w = _Writer(tree, prefix)
    body = w.body(tree.root, R, p, indent, root_extra)
    return MjcfFragments(body, "\n".join(w.actuators), "\n".join(w.equalities))


def _document(model: str, frag: MjcfFragments, standalone: bool = True) -> str:
    """Wrap fragments into a file. ``standalone=False`` leaves out ``<option>`` and the light (what
    an attached child should not bring into a scene)."""

    def block(tag: str, content: str) -> str:
        if not content.strip():
            return ""
        inner = "\n".join("    " + line for line in content.splitlines())
        return f"  <{tag}>\n{inner}\n  </{tag}>\n"

    option = f'  <option timestep="{_f(TIMESTEP)}" integrator="implicitfast"/>\n' if standalone else ""
    light = (
        '    <light name="robot_light" pos="0 0 3" dir="0 0 -1" directional="true"/>\n' if standalone else ""
    )
    return (
        f'<mujoco model="{model}">\n'
        '  <compiler angle="radian" autolimits="true"/>\n'
        f"{option}"
        "  <worldbody>\n"
        f"{light}"
        f"{frag.worldbody}\n"
        "  </worldbody>\n"
        f"{block('equality', frag.equality)}"
        f"{block('actuator', frag.actuator)}"
        "</mujoco>\n"
    )


def franka_inspire_fragments(T_world_base: ArrayLike | None = None, prefix: str = "") -> MjcfFragments:
    """Arm + hand fragments with the arm base (``panda_link0``) at ``T_world_base`` (4x4)."""
    return _fragments(franka_inspire_tree(), T_world_base, prefix, "    ")


def franka_inspire_mjcf(T_world_base: ArrayLike | None = None, prefix: str = "") -> str:
    """Complete MJCF of the arm with the Inspire hand on its flange."""
    return _document("franka_inspire", franka_inspire_fragments(T_world_base, prefix))


def inspire_hand_fragments(
    T_world_base: ArrayLike | None = None, floating: FloatingMode = "mocap", prefix: str = ""
) -> MjcfFragments:
    """Hand-alone fragments with the hand base at ``T_world_base``.

    ``floating``: ``"fixed"`` welds the base to the world; ``"free"`` gives it a free joint named
    ``hand_base_free``; ``"mocap"`` adds the free joint plus a mocap body ``hand_base_target``
    (same start pose) and a weld ``hand_base_weld`` pulling the hand onto it, so the hand is driven by
    writing ``data.mocap_pos/mocap_quat`` while still reacting to contacts. In ``"mocap"`` mode the
    mocap body is part of ``worldbody`` (a second top-level element).
    """
    n = prefix
    extra = f'      <freejoint name="{n}hand_base_free"/>' if floating in ("free", "mocap") else ""
    frag = _fragments(inspire_hand_tree(), T_world_base, prefix, "    ", extra)
    if floating != "mocap":
        return frag
    R, p = _pose_split(T_world_base)
    mocap = f'    <body name="{n}hand_base_target" mocap="true" {_pose_attrs(R, p)}/>'
    weld = (
        f'<weld name="{n}hand_base_weld" body1="{n}hand_base_target" body2="{n}hand_base" '
        f'solref="{_v(HAND_WELD_SOLREF)}"/>'
    )
    equality = "\n".join(x for x in (frag.equality, weld) if x)
    return MjcfFragments(mocap + "\n" + frag.worldbody, frag.actuator, equality)


def inspire_hand_mjcf(
    T_world_base: ArrayLike | None = None, floating: FloatingMode = "mocap", prefix: str = ""
) -> str:
    """Complete MJCF of the hand alone (see :func:`inspire_hand_fragments` for ``floating``)."""
    return _document("inspire_hand", inspire_hand_fragments(T_world_base, floating, prefix))


# --------------------------------------------------------------------------------------------
# MjSpec attachment
# --------------------------------------------------------------------------------------------


def _attach(scene_spec, xml: str, root: str, T_world_base: ArrayLike | None, prefix: str):
    import mujoco

    R, p = _pose_split(T_world_base)
    child = mujoco.MjSpec.from_string(xml)
    frame = scene_spec.worldbody.add_frame(pos=list(p), quat=list(_quat_wxyz(R)))
    scene_spec.attach(child, prefix=prefix, frame=frame)
    return scene_spec.body(prefix + root)


def attach_franka_inspire(scene_spec, T_world_base: ArrayLike | None = None, prefix: str = ""):
    """Attach the arm + hand to ``scene_spec`` (a ``mujoco.MjSpec``) with the base at
    ``T_world_base``; returns the root body spec (``prefix + "panda_link0"``). Actuators and mimic
    equalities come along; the scene's own compiler settings (degrees or radians) do not matter."""
    xml = _document("franka_inspire", franka_inspire_fragments(), standalone=False)
    return _attach(scene_spec, xml, "panda_link0", T_world_base, prefix)


def attach_inspire_hand(
    scene_spec, T_world_base: ArrayLike | None = None, floating: FloatingMode = "mocap", prefix: str = ""
):
    """Attach the hand alone (see :func:`inspire_hand_fragments`); returns the ``hand_base`` body."""
    xml = _document("inspire_hand", inspire_hand_fragments(None, floating), standalone=False)
    return _attach(scene_spec, xml, "hand_base", T_world_base, prefix)


# --------------------------------------------------------------------------------------------
# State helpers
# --------------------------------------------------------------------------------------------


def hand_joint_values(q_hand: ArrayLike) -> dict[str, float]:
    """All 12 hand joint values (mimic joints included) for canonical-order q (6,)."""
    q = np.asarray(q_hand, dtype=np.float64).reshape(6)
    values = {name: float(v) for name, v in zip(P.HAND_JOINT_NAMES, q, strict=True)}
    for tree_joint in inspire_hand_tree().joints():
        if tree_joint.mimic is not None:
            m = tree_joint.mimic
            values[tree_joint.name] = m.multiplier * values[m.joint] + m.offset
    return values


def set_hand_q(model, data, q_hand: ArrayLike, prefix: str = "", ctrl: bool = True) -> None:
    """Write canonical-order hand joints (and their mimics) into ``data.qpos``; with ``ctrl`` the
    hand servo targets too. Call ``mujoco.mj_forward`` afterwards for positions."""
    import mujoco

    for name, value in hand_joint_values(q_hand).items():
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
        data.qpos[model.jnt_qposadr[jid]] = value
        if ctrl and name in P.HAND_JOINT_NAMES:
            aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + name)
            data.ctrl[aid] = value


def set_arm_q(model, data, q_arm: ArrayLike, prefix: str = "", ctrl: bool = True) -> None:
    """Write the 7 arm joints (and servo targets with ``ctrl``)."""
    import mujoco

    q = np.asarray(q_arm, dtype=np.float64).reshape(7)
    for name, value in zip(P.PANDA_JOINT_NAMES, q, strict=True):
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + name)
        data.qpos[model.jnt_qposadr[jid]] = value
        if ctrl:
            aid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + name)
            data.ctrl[aid] = value


def set_robot_home(model, data, prefix: str = "", q_hand: ArrayLike = P.HAND_OPEN_Q) -> None:
    """Arm at ``PANDA_HOME_Q``, hand open (or ``q_hand``), zero velocities, servo targets matched."""
    import mujoco

    set_arm_q(model, data, P.PANDA_HOME_Q, prefix)
    set_hand_q(model, data, q_hand, prefix)
    data.qvel[:] = 0.0
    mujoco.mj_forward(model, data)


def actuator_ids(model, names: Sequence[str], prefix: str = "") -> FloatArray:
    """Actuator indices (int array) for joint/actuator names, e.g. ``HAND_JOINT_NAMES``."""
    import mujoco

    return np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_ACTUATOR, prefix + n) for n in names])


def qpos_addresses(model, names: Sequence[str], prefix: str = "") -> FloatArray:
    """qpos indices (int array) of named hinge joints."""
    import mujoco

    return np.array(
        [model.jnt_qposadr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + n)] for n in names]
    )
