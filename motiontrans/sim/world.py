"""One compiled collection world: a scene, a task's props, the scene's clutter, an embodiment and
the egocentric camera, with the handles the demonstrators, recorders and predicates need.

A world is compiled once per (scene, task, embodiment, image size) and reused for every episode:
static props are mocap bodies and movable props have free joints, so :meth:`World.reset` places a
new arrangement without recompiling (and one ``mujoco.Renderer`` serves all episodes).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.sim.camera import CameraIntrinsics, opencv_pose_to_mujoco
from motiontrans.sim.mjcf import attrs, tag
from motiontrans.sim.props import HELD_COLLISION, PROP_COLLISION, Prop
from motiontrans.sim.scenes import (
    Scene,
    distractor_props,
    hidden_position,
    scene_assets_xml,
    scene_worldbody_xml,
)
from motiontrans.workspace import ROBOT_BASE_POS

Embodiment = Literal["robot", "human", "none"]
EMBODIMENTS: tuple[str, ...] = ("robot", "human", "none")
CAMERA_NAME = "ego"
# 5 ms: 10 physics steps per 20 Hz control tick (scripted grasps, pushes and presses are as
# reliable as at 2 ms, at 2.5x the speed). MuJoCo stiffens nothing beyond 2 timesteps, so the robot
# model's mimic equalities (solref 5 ms) act with a 10 ms time constant here.
TIMESTEP = 0.005
# The hand body the grasp assist welds held props to (the robot only: human sessions are kinematic).
HAND_BODY = {"robot": "hand_base"}
# The body whose subtree is "the hand" for contact checks, per embodiment.
HAND_ROOT = {"robot": "hand_base", "human": "avatar_"}
GRASP_WELD_SOLREF = (0.01, 1.0)
UPPER_ARM_BODY = "ego_upper_arm"
SLEEVE_RGBA = (0.2, 0.28, 0.45, 1.0)
VERTEX_AXES = ("x", "y", "z")


@dataclass(frozen=True)
class Placement:
    """Where a prop goes at reset: table position (x, y), yaw and height of its origin."""

    x: float
    y: float
    yaw: float = 0.0
    z: float = 0.0

    def matrix(self) -> FloatArray:
        T = np.eye(4)
        T[:3, :3] = Rotation.from_euler("z", self.yaw).as_matrix()
        T[:3, 3] = (self.x, self.y, self.z)
        return T


def robot_base_matrix() -> FloatArray:
    T = np.eye(4)
    T[:3, 3] = ROBOT_BASE_POS
    return T


def _mj_quat(R: FloatArray) -> FloatArray:
    x, y, z, w = Rotation.from_matrix(R).as_quat()
    return np.array([w, x, y, z])


def world_xml(
    scene: Scene,
    props: Sequence[Prop],
    embodiment: Embodiment,
    intrinsics: CameraIntrinsics,
    embodiment_xml: tuple[str, str, str, str] = ("", "", "", ""),
) -> str:
    """The full MJCF text. ``embodiment_xml`` = (assets, worldbody, actuator, equality) fragments."""
    assets, body, actuator, equality = embodiment_xml
    welds = ""
    hand = HAND_BODY.get(embodiment)
    if hand is not None:
        for prop in props:
            if prop.movable:
                welds += tag(
                    "weld",
                    name=f"grasp_{prop.name}",
                    body1=hand,
                    body2=prop.name,
                    active=False,
                    solref=GRASP_WELD_SOLREF,
                )
    cam = tag(
        "camera",
        name=CAMERA_NAME,
        mode="fixed",
        pos=(0.0, 0.0, 0.5),
        quat=(1.0, 0.0, 0.0, 0.0),
        **intrinsics.mjcf_attributes(),
    )
    prop_xml = "".join(
        prop.body((0.0, 0.0, 0.0) if prop.movable else hidden_position(i)) for i, prop in enumerate(props)
    )
    return (
        '<mujoco model="motiontrans_world">'
        '<compiler angle="radian" autolimits="true"/>'
        f"<option {attrs(timestep=TIMESTEP, integrator='implicitfast', cone='elliptic', impratio=5.0)}/>"
        "<visual>"
        f"{tag('global', offwidth=intrinsics.width, offheight=intrinsics.height)}"
        f"{tag('quality', shadowsize=0, offsamples=0)}"
        f"{tag('headlight', ambient=scene.ambient, diffuse=(0.2, 0.2, 0.2), specular=(0.0, 0.0, 0.0))}"
        f"{tag('map', znear=0.01, zfar=20.0)}"
        "</visual>"
        f"<asset>{scene_assets_xml(scene)}{assets}</asset>"
        f"<worldbody>{scene_worldbody_xml(scene)}{cam}{prop_xml}{body}</worldbody>"
        f"<equality>{equality}{welds}</equality>"
        + (f"<actuator>{actuator}</actuator>" if actuator else "")
        + "</mujoco>"
    )


class World:
    """A compiled world plus name -> index maps. Not thread-safe (one MjData)."""

    def __init__(
        self,
        scene: Scene,
        task_props: Sequence[Prop],
        embodiment: Embodiment,
        intrinsics: CameraIntrinsics,
        *,
        with_distractors: bool = True,
    ) -> None:
        import mujoco  # late: MUJOCO_GL must be set before the first import

        self._mj = mujoco
        if embodiment not in EMBODIMENTS:
            raise ValueError(f"unknown embodiment {embodiment!r}")
        self.scene = scene
        self.embodiment: Embodiment = embodiment
        self.intrinsics = intrinsics
        self.task_props: tuple[Prop, ...] = tuple(task_props)
        self.distractors: tuple[Prop, ...] = distractor_props(scene) if with_distractors else ()
        self.props: dict[str, Prop] = {p.name: p for p in (*self.task_props, *self.distractors)}
        if len(self.props) != len(self.task_props) + len(self.distractors):
            raise ValueError("prop names must be unique")
        self.T_world_base = robot_base_matrix()
        fragments = self._embodiment_fragments()
        self.xml = world_xml(scene, list(self.props.values()), embodiment, intrinsics, fragments)
        self.model = mujoco.MjModel.from_xml_string(self.xml)
        self.data = mujoco.MjData(self.model)
        m = self.model
        self.camera_id = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_CAMERA, CAMERA_NAME)
        self.body_id = {name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, name) for name in self.props}
        self.free_qpos: dict[str, int] = {}
        self.free_qvel: dict[str, int] = {}
        self.mocap_id: dict[str, int] = {}
        for name, prop in self.props.items():
            bid = self.body_id[name]
            if prop.movable:
                jid = m.body_jntadr[bid]
                self.free_qpos[name] = int(m.jnt_qposadr[jid])
                self.free_qvel[name] = int(m.jnt_dofadr[jid])
            else:
                self.mocap_id[name] = int(m.body_mocapid[bid])
        self.joint_qpos: dict[str, int] = {}
        for prop in self.props.values():
            for joint in prop.joints:
                self.joint_qpos[joint] = self._joint_qpos_address(joint)
        self.weld_id = {
            name: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_EQUALITY, f"grasp_{name}")
            for name, prop in self.props.items()
            if prop.movable and embodiment in HAND_BODY
        }
        # Geoms of each prop's subtree (the prop body and its children).
        self.prop_geoms: dict[str, np.ndarray] = {
            name: self._subtree_geoms(bid) for name, bid in self.body_id.items()
        }
        self.hand_body_id = (
            mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, HAND_BODY[embodiment])
            if embodiment in HAND_BODY
            else -1
        )
        self.hand_geoms = self._hand_geoms()
        # geom id -> index into prop_names (-1: not a prop geom), for fast contact lookups
        self.prop_names: tuple[str, ...] = tuple(self.props)
        self.geom_prop = np.full(m.ngeom, -1, dtype=np.int64)
        for i, name in enumerate(self.prop_names):
            self.geom_prop[self.prop_geoms[name]] = i
        self.geom_is_hand = np.zeros(m.ngeom, dtype=bool)
        self.geom_is_hand[self.hand_geoms] = True
        self.light_diffuse0 = m.light_diffuse.copy()
        self.geom_contype0 = m.geom_contype.copy()
        self.geom_conaffinity0 = m.geom_conaffinity.copy()

    # -- construction -----------------------------------------------------------------------------
    def _embodiment_fragments(self) -> tuple[str, str, str, str]:
        if self.embodiment == "robot":
            from motiontrans.robots.mjcf import franka_inspire_fragments

            frag = franka_inspire_fragments(self.T_world_base)
            return ("", frag.worldbody, frag.actuator, frag.equality)
        if self.embodiment == "human":
            from motiontrans.human.avatar import hand_avatar_fragments

            frag = hand_avatar_fragments("right")
            # The avatar ends at the elbow; a sleeved upper arm (visual only) completes the view.
            sleeve = (
                f"<body {attrs(name=UPPER_ARM_BODY, mocap=True, pos=(0.0, -0.2, -0.5))}>"
                + tag(
                    "geom",
                    name=UPPER_ARM_BODY,
                    type="capsule",
                    size=(0.042, 0.15),
                    rgba=SLEEVE_RGBA,
                    contype=0,
                    conaffinity=0,
                    group=1,
                )
                + "</body>"
            )
            return ("", frag.worldbody + sleeve, frag.actuator, frag.equality)
        return ("", "", "", "")

    def _joint_qpos_address(self, joint: str) -> int:
        """qpos address of a named joint, or of a vertex coordinate ``"<body>:<axis>"`` (axis x, y or
        z): the axis-th of the three slide joints MuJoCo's ``flexcomp`` gives each vertex body of a
        cloth. Those joints have no names, so the cloth's vertices are addressed through their bodies
        and read and set like any other prop joint (traces, kinematic demos)."""
        mj, m = self._mj, self.model
        if ":" not in joint:
            jid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, joint)
            if jid < 0:
                raise KeyError(f"no joint {joint!r} in the world model")
            return int(m.jnt_qposadr[jid])
        body, axis = joint.rsplit(":", 1)
        bid = mj.mj_name2id(m, mj.mjtObj.mjOBJ_BODY, body)
        if bid < 0 or axis not in VERTEX_AXES or m.body_jntnum[bid] != len(VERTEX_AXES):
            raise KeyError(f"no vertex coordinate {joint!r} (a flex vertex body with 3 slide joints)")
        return int(m.jnt_qposadr[m.body_jntadr[bid] + VERTEX_AXES.index(axis)])

    def _hand_geoms(self) -> np.ndarray:
        m, mj = self.model, self._mj
        if self.embodiment == "robot":
            return self.subtree_geoms(HAND_ROOT["robot"])
        if self.embodiment == "human":
            names = [mj.mj_id2name(m, mj.mjtObj.mjOBJ_GEOM, g) or "" for g in range(m.ngeom)]
            return np.array([g for g, n in enumerate(names) if n.startswith("avatar_")], dtype=np.int64)
        return np.zeros(0, dtype=np.int64)

    def touching(self) -> set[str]:
        """Props (by name) in contact with a hand geom at the current state (after forward/step)."""
        d = self.data
        n = d.ncon
        if n == 0 or len(self.hand_geoms) == 0:
            return set()
        pairs = d.contact.geom[:n]
        hand = self.geom_is_hand[pairs]
        other = np.where(
            hand[:, 0] & ~hand[:, 1], pairs[:, 1], np.where(hand[:, 1] & ~hand[:, 0], pairs[:, 0], -1)
        )
        idx = self.geom_prop[other[other >= 0]]
        return {self.prop_names[i] for i in set(idx.tolist()) if i >= 0}

    def _subtree_geoms(self, root: int) -> np.ndarray:
        m = self.model
        bodies = [b for b in range(m.nbody) if self._is_descendant(b, root)]
        geoms = [g for b in bodies for g in range(m.body_geomadr[b], m.body_geomadr[b] + m.body_geomnum[b])]
        return np.array(sorted(geoms), dtype=np.int64)

    def _is_descendant(self, body: int, root: int) -> bool:
        m = self.model
        while body > 0:
            if body == root:
                return True
            body = int(m.body_parentid[body])
        return root == 0

    def subtree_geoms(self, body_name: str) -> np.ndarray:
        bid = self._mj.mj_name2id(self.model, self._mj.mjtObj.mjOBJ_BODY, body_name)
        if bid < 0:
            raise KeyError(f"no body {body_name!r}")
        return self._subtree_geoms(bid)

    # -- state ------------------------------------------------------------------------------------
    def reset(self, placements: Mapping[str, Placement], light_scale: np.ndarray | None = None) -> None:
        """Fresh physics state with props at ``placements``; props not listed are hidden."""
        mj, m, d = self._mj, self.model, self.data
        mj.mj_resetData(m, d)
        m.geom_contype[:] = self.geom_contype0
        m.geom_conaffinity[:] = self.geom_conaffinity0
        for eid in self.weld_id.values():
            d.eq_active[eid] = 0
        for i, (name, prop) in enumerate(self.props.items()):
            place = placements.get(name)
            pos = (place.x, place.y, place.z) if place is not None else hidden_position(i)
            quat = (
                np.array([math.cos(place.yaw / 2), 0.0, 0.0, math.sin(place.yaw / 2)])
                if place
                else np.array([1.0, 0.0, 0.0, 0.0])
            )
            if prop.movable:
                adr = self.free_qpos[name]
                d.qpos[adr : adr + 3] = pos
                d.qpos[adr + 3 : adr + 7] = quat
            else:
                d.mocap_pos[self.mocap_id[name]] = pos
                d.mocap_quat[self.mocap_id[name]] = quat
        for prop in self.props.values():
            for joint in prop.joints:
                d.qpos[self.joint_qpos[joint]] = m.qpos0[self.joint_qpos[joint]]
        scale = np.ones(m.nlight) if light_scale is None else np.resize(np.asarray(light_scale), m.nlight)
        m.light_diffuse[:] = self.light_diffuse0 * scale[:, None]
        mj.mj_forward(m, d)

    def set_joint(self, joint: str, value: float) -> None:
        self.data.qpos[self.joint_qpos[joint]] = value

    def joint(self, joint: str) -> float:
        return float(self.data.qpos[self.joint_qpos[joint]])

    def prop_pose(self, name: str) -> FloatArray:
        """4x4 world pose of a prop's body."""
        bid = self.body_id[name]
        T = np.eye(4)
        T[:3, :3] = self.data.xmat[bid].reshape(3, 3)
        T[:3, 3] = self.data.xpos[bid]
        return T

    def set_prop_pose(self, name: str, T: FloatArray) -> None:
        """Place a prop kinematically (free joint qpos or mocap pose); call ``mj_forward`` after."""
        quat = _mj_quat(np.asarray(T)[:3, :3])
        if self.props[name].movable:
            adr = self.free_qpos[name]
            self.data.qpos[adr : adr + 3] = T[:3, 3]
            self.data.qpos[adr + 3 : adr + 7] = quat
            vadr = self.free_qvel[name]
            self.data.qvel[vadr : vadr + 6] = 0.0
        else:
            self.data.mocap_pos[self.mocap_id[name]] = T[:3, 3]
            self.data.mocap_quat[self.mocap_id[name]] = quat

    def set_prop_held_collision(self, name: str, held: bool) -> None:
        """Switch a prop between its normal contacts and "held" contacts (no hand contact)."""
        geoms = self.prop_geoms[name]
        for g in geoms:
            if self.geom_contype0[g] == 0 and self.geom_conaffinity0[g] == 0:
                continue  # visual-only geoms stay visual-only
            if held:
                self.model.geom_contype[g] = HELD_COLLISION["contype"]
                self.model.geom_conaffinity[g] = HELD_COLLISION["conaffinity"]
            else:
                self.model.geom_contype[g] = self.geom_contype0[g]
                self.model.geom_conaffinity[g] = self.geom_conaffinity0[g]

    # -- camera -----------------------------------------------------------------------------------
    def set_camera_pose(self, T_world_camera_cv: FloatArray) -> None:
        """Put the egocentric camera at an OpenCV-optical-frame world pose (takes effect at the next
        ``mj_forward``/``mj_camlight``)."""
        T_mj = opencv_pose_to_mujoco(np.asarray(T_world_camera_cv, dtype=np.float64))
        self.model.cam_pos[self.camera_id] = T_mj[:3, 3]
        self.model.cam_quat[self.camera_id] = _mj_quat(T_mj[:3, :3])

    def update_camera(self) -> None:
        """Recompute camera (and light) poses after :meth:`set_camera_pose` without a full forward."""
        self._mj.mj_camlight(self.model, self.data)

    def camera_pose(self) -> FloatArray:
        """Current OpenCV-optical world pose of the camera (from ``data``; after ``mj_forward``)."""
        from motiontrans.sim.camera import mujoco_pose_to_opencv

        T = np.eye(4)
        T[:3, :3] = self.data.cam_xmat[self.camera_id].reshape(3, 3)
        T[:3, 3] = self.data.cam_xpos[self.camera_id]
        return mujoco_pose_to_opencv(T)

    def forward(self) -> None:
        self._mj.mj_forward(self.model, self.data)


__all__ = ["CAMERA_NAME", "EMBODIMENTS", "PROP_COLLISION", "Embodiment", "Placement", "World", "world_xml"]
