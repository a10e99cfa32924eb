"""Scripted human demonstrations: the hand avatar plays a task plan with human timing.

The same embodiment-neutral plan as the robot's is played **2.25x faster** (the paper's observed
human/robot speed ratio) with natural variability: every waypoint's duration is jittered, the
wrist sways a few millimetres, and the plan itself already carries small position/orientation
noise. The world is kinematic (no physics): the avatar's mocap bodies are posed from the skeleton,
a held prop follows the wrist rigidly, a released prop drops onto whatever support lies under it,
and articulated props (stapler, laptop, dice roll) follow the values the plan gives at its
waypoints. That is enough for images and keypoints to look right; human tasks are never scored
against physics except through the same trace predicates as robot episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation, Slerp

from motiontrans.geometry import FloatArray, invert
from motiontrans.human import hand as H
from motiontrans.robots.portable import dot, matmul, norm
from motiontrans.sim.motion import HandPose, Trajectory, Waypoint, build_trajectory, pose
from motiontrans.sim.props import Prop
from motiontrans.sim.world import UPPER_ARM_BODY, World

HUMAN_SPEEDUP = 2.25
HEADSET_HZ = 30
DURATION_JITTER = (0.85, 1.2)
SWAY_MM = 3.0  # standard deviation of the slow wrist sway per axis
GRAVITY = 9.81

# Grasp frame G in the OpenXR wrist frame (wrist: -z along the fingers, +y dorsal, x = y cross z
# towards the little finger; G: x along the fingers, z out of the palm, y towards the little finger).
_R_WRIST_G = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, -1.0], [-1.0, 0.0, 0.0]])
T_WRIST_GRASP = pose(_R_WRIST_G, (-0.008, -0.036, -0.092))
T_WRIST_TIP = pose(_R_WRIST_G, H.hand_forward(H.preset("point")).joint("index_tip"))
T_WRIST_FRAME = {"grasp": T_WRIST_GRASP, "tip": T_WRIST_TIP}

_RELAXED = H.preset("relaxed")
_OPEN = H.preset("open")
_POWER = H.preset("power_grasp")
_POINT = H.preset("point")


def human_hand_angles(hand: HandPose) -> FloatArray:
    """Avatar joint angles (20,) for an embodiment-neutral hand pose."""
    a = hand.amount
    if hand.kind == "open":
        return H.interpolate_angles(_RELAXED, _OPEN, 0.6 * a)
    if hand.kind in ("grasp", "wrap"):  # a person's thumb follows the fingers in one motion
        return H.interpolate_angles(_RELAXED, _POWER, min(1.0, a / 0.6))
    if hand.kind == "point":
        return H.interpolate_angles(_RELAXED, _POINT, a)
    return H.interpolate_angles(_OPEN, _RELAXED, 0.4 * a)


def human_closure(angles: FloatArray) -> float:
    """Closure in [0, 1]: mean finger MCP+PIP flexion relative to the power grasp."""
    idx = [H.ANGLE_INDEX[f"{f}_{j}"] for f in H.FINGERS for j in ("mcp_flex", "pip_flex")]
    ref = float(np.mean(_POWER[idx]))
    return float(np.clip(np.mean(angles[idx]) / ref * 0.6, 0.0, 1.0))


# A seated user's right shoulder in the sim world (below and right of the default head position)
# and arm segment lengths: used only to point the avatar's forearm at a plausible elbow.
SHOULDER = np.array([-0.1, -0.19, 0.22])
ELBOW_MIN_Z = 0.03
UPPER_ARM = 0.30
FOREARM = 0.25
_ELBOW_PREFERENCE = np.array([0.0, -0.45, -1.0]) / math.hypot(0.45, 1.0)  # elbow down and out


def elbow_position(wrist: FloatArray, shoulder: FloatArray = SHOULDER) -> FloatArray:
    """Elbow of a two-link arm reaching ``wrist`` from ``shoulder``: on the circle of possible
    elbows, the one swung furthest down and outwards that stays above the table top. Out of reach,
    the forearm keeps its length and the upper arm stretches."""
    d = np.asarray(wrist, dtype=np.float64) - shoulder
    L = norm(d)
    u = d / max(L, 1e-9)
    if L >= UPPER_ARM + FOREARM - 1e-6:
        return np.asarray(wrist, dtype=np.float64) - FOREARM * u
    L = max(L, abs(UPPER_ARM - FOREARM) + 1e-6)
    x0 = (UPPER_ARM**2 - FOREARM**2 + L**2) / (2.0 * L)
    r = math.sqrt(max(UPPER_ARM**2 - x0**2, 0.0))
    a = np.cross(u, [0.0, 0.0, 1.0])
    if norm(a) < 1e-6:
        a = np.array([1.0, 0.0, 0.0])
    a /= norm(a)
    b = np.cross(u, a)
    angles = np.linspace(0.0, 2.0 * math.pi, 72, endpoint=False)
    ring = shoulder + x0 * u + r * (np.cos(angles)[:, None] * a + np.sin(angles)[:, None] * b)
    score = matmul(ring - shoulder, _ELBOW_PREFERENCE)
    score = np.where(ring[:, 2] >= ELBOW_MIN_Z, score, score - 10.0)
    return ring[int(np.argmax(score))]


def _quat_z_to(d: FloatArray) -> FloatArray:
    """wxyz quaternion of the shortest rotation taking +z onto the unit vector ``d``."""
    q = np.array([1.0 + d[2], -d[1], d[0], 0.0])
    n = norm(q)
    return q / n if n > 1e-9 else np.array([0.0, 1.0, 0.0, 0.0])


def upper_arm_pose(
    elbow: FloatArray, shoulder: FloatArray = SHOULDER
) -> tuple[FloatArray, FloatArray, float]:
    """(position, wxyz quaternion, half length) of the sleeve capsule between elbow and shoulder."""
    d = shoulder - elbow
    length = norm(d)
    return 0.5 * (elbow + shoulder), _quat_z_to(d / length), 0.5 * length


def forearm_quat_wxyz(T_world_wrist: FloatArray, elbow: FloatArray | None = None) -> FloatArray:
    """Orientation for the avatar's wrist body whose +z (the forearm capsule) points at the elbow;
    x stays as close as possible to the wrist joint's x."""
    w = T_world_wrist[:3, 3]
    f = (elbow_position(w) if elbow is None else elbow) - w
    f /= norm(f)
    x = T_world_wrist[:3, 0] - dot(T_world_wrist[:3, 0], f) * f
    n = norm(x)
    x = x / n if n > 1e-6 else np.cross(f, [0.0, 0.0, 1.0]) / norm(np.cross(f, [0.0, 0.0, 1.0]))
    R = np.stack([x, np.cross(f, x), f], axis=1)
    qx, qy, qz, qw = Rotation.from_matrix(R).as_quat()
    return np.array([qw, qx, qy, qz])


def wrist_for(waypoint: Waypoint) -> FloatArray:
    """The default-size hand's wrist pose for a waypoint."""
    return waypoint.T_world_frame @ invert(T_WRIST_FRAME[waypoint.frame])


def scaled_wrist_frames(scale: float) -> dict[str, FloatArray]:
    """The grasp / tip frames in the wrist frame of a hand ``scale`` times the default size."""
    out = {}
    for name, T in T_WRIST_FRAME.items():
        T = T.copy()
        T[:3, 3] *= scale
        out[name] = T
    return out


@dataclass(frozen=True)
class HumanFrame:
    """The true state of one headset sample."""

    index: int
    t: float
    T_world_wrist: FloatArray
    angles: FloatArray  # (20,) true avatar joint angles
    hand: H.HandPose  # the 26 joints in the sim world
    held: str | None
    label: str


class _PropTimeline:
    """Joint values / poses the plan sets at keyframes, interpolated with the hand's progress."""

    def __init__(
        self, traj: Trajectory, initial_joints: dict[str, float], initial_poses: dict[str, FloatArray]
    ):
        self.traj = traj
        self.joint_keys: dict[str, list[float]] = {}
        for name, v0 in initial_joints.items():
            vals, cur = [], v0
            for key in traj.keyframes:
                if key.waypoint is not None and name in key.waypoint.joints:
                    cur = float(key.waypoint.joints[name])
                vals.append(cur)
            self.joint_keys[name] = vals
        self.pose_keys: dict[str, list[FloatArray]] = {}
        for name, T0 in initial_poses.items():
            poses: list[FloatArray] = []
            cur_T = T0
            for key in traj.keyframes:
                if key.waypoint is not None and name in key.waypoint.prop_poses:
                    cur_T = np.asarray(key.waypoint.prop_poses[name], dtype=np.float64)
                poses.append(cur_T)
            if any(not np.allclose(p, T0) for p in poses):
                self.pose_keys[name] = poses

    def joints(self, t: float) -> dict[str, float]:
        i, s = self.traj.progress(t)
        return {name: (1.0 - s) * v[i] + s * v[i + 1] for name, v in self.joint_keys.items()}

    def poses(self, t: float) -> dict[str, FloatArray]:
        i, s = self.traj.progress(t)
        out = {}
        for name, poses in self.pose_keys.items():
            a, b = poses[i], poses[i + 1]
            T = np.eye(4)
            T[:3, 3] = (1.0 - s) * a[:3, 3] + s * b[:3, 3]
            T[:3, :3] = Slerp([0.0, 1.0], Rotation.from_matrix(np.stack([a[:3, :3], b[:3, :3]])))(
                [s]
            ).as_matrix()[0]
            out[name] = T
        return out


def _sway(rng: np.random.Generator) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Frequencies, phases and amplitudes (3 axes x 3 sinusoids) of a slow wrist sway."""
    freqs = rng.uniform(0.3, 1.5, size=(3, 3))
    phases = rng.uniform(0.0, 2.0 * math.pi, size=(3, 3))
    amps = rng.uniform(0.5, 1.0, size=(3, 3))
    amps *= SWAY_MM * 1e-3 * math.sqrt(2.0) / np.linalg.norm(amps, axis=1, keepdims=True)
    return freqs, phases, amps


class HumanDemo:
    """Plays a plan on a human world; ``frames`` are the true per-sample states."""

    def __init__(
        self,
        world: World,
        props: dict[str, Prop],
        supports: list[Prop],
        skeleton: H.HandSkeleton = H.DEFAULT_SKELETON,
    ) -> None:
        from motiontrans.human.avatar import HandAvatar

        if world.embodiment != "human":
            raise ValueError("HumanDemo needs a human world")
        self.world = world
        # The operator's hand: the grasp and fingertip frames move with its size.
        self.skeleton = skeleton
        self.wrist_frames = scaled_wrist_frames(skeleton.hand_length / H.DEFAULT_SKELETON.hand_length)
        self.T_wrist_grasp = self.wrist_frames["grasp"]
        self.avatar = HandAvatar(world.model)
        import mujoco

        sleeve = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_BODY, UPPER_ARM_BODY)
        self.sleeve_mocap = int(world.model.body_mocapid[sleeve])
        self.sleeve_geom = mujoco.mj_name2id(world.model, mujoco.mjtObj.mjOBJ_GEOM, UPPER_ARM_BODY)
        self.props = props
        self.supports = supports

    def build(self, plan_start: Waypoint, plan: list[Waypoint], rng: np.random.Generator) -> Trajectory:
        jitter = rng.uniform(*DURATION_JITTER, size=len(plan))
        self._sway = _sway(rng)
        return build_trajectory(
            plan,
            self.wrist_for(plan_start),
            human_hand_angles(plan_start.hand),
            self.wrist_for,
            human_hand_angles,
            time_scale=1.0 / HUMAN_SPEEDUP,
            duration_jitter=lambda i: float(jitter[i]),
            lead_in=0.6,
        )

    def wrist_for(self, waypoint: Waypoint) -> FloatArray:
        """This operator's wrist pose for a waypoint."""
        return waypoint.T_world_frame @ invert(self.wrist_frames[waypoint.frame])

    def _support_z(self, xy: FloatArray, exclude: str) -> float:
        best = 0.0
        for prop in self.supports:
            if prop.name == exclude or prop.name not in self.world.props:
                continue
            T = self.world.prop_pose(prop.name)
            yaw = math.atan2(T[1, 0], T[0, 0])
            if prop.inside((T[0, 3], T[1, 3], yaw), xy[None, :])[0]:
                best = max(best, T[2, 3] + prop.support_z)
        return best

    def run(self, traj: Trajectory, initial_joints: dict[str, float], on_frame=None) -> list[HumanFrame]:
        """Sample at the headset rate, pose the world at every sample (then call ``on_frame``)."""
        w = self.world
        freqs, phases, amps = self._sway
        initial_poses = {name: w.prop_pose(name) for name in self.props if self.props[name].movable}
        timeline = _PropTimeline(traj, dict(initial_joints), initial_poses)
        events = [(k.t, k.waypoint) for k in traj.keyframes if k.waypoint is not None and k.waypoint.event]
        n = math.ceil(traj.duration * HEADSET_HZ) + 1
        held: str | None = None
        T_wrist_prop = np.eye(4)
        falling: dict[str, tuple[float, FloatArray, float]] = {}
        frames: list[HumanFrame] = []
        ev = 0
        for k in range(n):
            t = k / HEADSET_HZ
            T_wrist, angles = traj.sample(t)
            sway = np.einsum("ij,ij->i", amps, np.sin(2.0 * math.pi * freqs * t + phases))
            T_wrist = T_wrist.copy()
            T_wrist[:3, 3] += sway
            while ev < len(events) and events[ev][0] <= t + 1e-9:
                wp = events[ev][1]
                assert wp is not None
                if wp.event == "attach" and wp.prop in self.props:
                    held = wp.prop
                    T_wrist_prop = invert(T_wrist) @ w.prop_pose(held)
                elif wp.event == "release" and held is not None:
                    T_rel = w.prop_pose(held)
                    falling[held] = (t, T_rel, self._support_z(T_rel[:2, 3], held))
                    held = None
                ev += 1
            for name, value in timeline.joints(t).items():
                w.set_joint(name, value)
            for name, T in timeline.poses(t).items():
                w.set_prop_pose(name, T)
            if held is not None:
                w.set_prop_pose(held, T_wrist @ T_wrist_prop)
            for name, (t0, T0, rest_z) in list(falling.items()):
                w.set_prop_pose(name, _fall(T0, rest_z, t - t0))
            skeleton = H.hand_forward(angles, T_wrist, skeleton=self.skeleton)
            self.avatar.apply(w.data, skeleton)
            # The avatar's forearm is rigid along the wrist frame; a real wrist bends, so point the
            # forearm at a plausible elbow instead (rendering only: the joints are unchanged).
            elbow = elbow_position(T_wrist[:3, 3])
            w.data.mocap_quat[self.avatar.wrist_mocap] = forearm_quat_wxyz(T_wrist, elbow)
            pos, quat, half = upper_arm_pose(elbow)
            w.data.mocap_pos[self.sleeve_mocap], w.data.mocap_quat[self.sleeve_mocap] = pos, quat
            w.model.geom_size[self.sleeve_geom, 1] = half
            w.model.geom_rbound[self.sleeve_geom] = half + w.model.geom_size[self.sleeve_geom, 0]
            w.forward()
            frame = HumanFrame(k, t, T_wrist, angles, skeleton, held, traj.label(t))
            frames.append(frame)
            if on_frame is not None:
                on_frame(frame)
        return frames


def _fall(T0: FloatArray, rest_z: float, dt: float) -> FloatArray:
    """A released prop falling straight down and landing upright (yaw kept) on ``rest_z``."""
    z0 = T0[2, 3]
    drop = max(z0 - rest_z, 0.0)
    t_land = math.sqrt(2.0 * drop / GRAVITY) if drop > 0 else 0.0
    s = 1.0 if t_land == 0.0 else min(dt / t_land, 1.0)
    T = T0.copy()
    T[2, 3] = max(rest_z, z0 - 0.5 * GRAVITY * dt * dt)
    yaw = math.atan2(T0[1, 0], T0[0, 0])
    upright = Rotation.from_euler("z", yaw)
    T[:3, :3] = Slerp([0.0, 1.0], Rotation.concatenate([Rotation.from_matrix(T0[:3, :3]), upright]))(
        [s]
    ).as_matrix()[0]
    return T
