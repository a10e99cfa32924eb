"""Scripted robot demonstrations: a plan played through IK on the Franka + Inspire model.

The "operator" is a smooth teleoperation-like target stream at 20 Hz (the paper's robot loop):
every control tick the planned hand-base pose is solved to arm joints by damped-least-squares IK
(``FrankaKinematics``, warm-started at the previous solution) and sent with the hand command to the
position servos; the physics runs at 500 Hz in between, with servo targets interpolated linearly
(as the real arm's controller interpolates between teleop commands). The grasp assist
(:mod:`motiontrans.sim.grasp`) is applied every tick.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from motiontrans.geometry import FloatArray, invert
from motiontrans.robots import params as RP
from motiontrans.robots.portable import compose, gram, matmul, norm, solve_spd
from motiontrans.sim.grasp import GRASP_RULE, GraspAssist, GraspRule, robot_closure
from motiontrans.sim.motion import HandPose, Trajectory, Waypoint, build_trajectory, pose
from motiontrans.sim.world import TIMESTEP, World

ROBOT_HZ = 20
SUBSTEPS = round(1.0 / (ROBOT_HZ * TIMESTEP))
# Servo targets move in this many steps per tick (linear interpolation of the 20 Hz command).
CTRL_CHUNKS = 2

# Hand frames in the Inspire hand base (see motion.py for their meaning). Hand base axes: fingers
# +z, palm normal +x, index side +y; G: x = fingers, z = palm normal, y = z x x = -y_hand.
# The grasp centre moves with the object's width: a wide object (>= 6 cm) sits against the palm,
# a thin one (<= 3 cm) where the curled fingertips meet the thumb.
_R_HAND_G = np.array([[0.0, 0.0, 1.0], [0.0, -1.0, 0.0], [1.0, 0.0, 0.0]])
_GRASP_CENTRE_WIDE = np.array([0.045, 0.0, 0.135])
_GRASP_CENTRE_THIN = np.array([0.058, 0.0, 0.148])
T_HANDBASE_GRASP = pose(_R_HAND_G, _GRASP_CENTRE_WIDE)
T_HANDBASE_TIP = pose(_R_HAND_G, RP.FINGERS[0].tip_at_zero)
T_HANDBASE_FRAME = {"grasp": T_HANDBASE_GRASP, "tip": T_HANDBASE_TIP}


def handbase_grasp_frame(width: float = 0.0) -> FloatArray:
    """T_handbase_G for an object of ``width`` across the grasp (0: the default, wide objects)."""
    if width <= 0.0:
        return T_HANDBASE_GRASP
    s = float(np.clip((0.06 - width) / 0.03, 0.0, 1.0))
    return pose(_R_HAND_G, (1.0 - s) * _GRASP_CENTRE_WIDE + s * _GRASP_CENTRE_THIN)


# IK: posture the null space pulls towards (elbow up, wrist comfortable for palm-down work in front
# of the base), damping, step cap (rad) and iterations per control tick (warm-started).
IK_REST_Q = np.array([0.49, 0.33, 0.27, -2.16, -1.16, 2.61, -0.57])
IK_DAMPING = 1e-4
IK_MAX_STEP = 0.3
IK_NULL_GAIN = 0.05
IK_ITERS = 30
IK_FULL_ITERS = 300  # a full solve (start poses, reachability)
# A full solve has stalled when its position error fell by less than 0.1 mm over 20 iterations.
IK_STALL_M = 1e-4
IK_STALL_WINDOW = 20
_LIMIT_MARGIN = 0.05

# Thumb yaw used while pre-shaping / grasping / pointing (rad).
_THUMB_OPPOSED = 1.15


def robot_hand_q(hand: HandPose) -> FloatArray:
    """Canonical-order Inspire joints (pinky, ring, middle, index, thumb_bend, thumb_rotation)."""
    a = hand.amount
    if hand.kind == "open":
        f = 0.25 * a  # pre-shape: fingers slightly curled, thumb turning towards opposition
        q = (f, f, f, f, 0.0, 0.25 + 0.9 * a)
    elif hand.kind == "grasp":
        f = 1.47 * a
        q = (f, f, f, f, 0.6 * min(1.0, 1.2 * a), _THUMB_OPPOSED)
    elif hand.kind == "wrap":  # fingers closed, thumb not yet turned in (a thumb-last grasp)
        f = 1.47 * a
        q = (f, f, f, f, 0.0, 0.25)
    elif hand.kind == "point":
        f = 1.4 * a
        q = (f, f, f, 0.0, 0.5 * a, 0.25 + (_THUMB_OPPOSED - 0.25) * a)
    else:  # flat: fingers straight, thumb tucked
        q = (0.0, 0.0, 0.0, 0.0, 0.2 * a, 0.25 + 0.5 * a)
    return RP.clip_hand_q(np.array(q, dtype=np.float64))


def _rotvec(R: FloatArray) -> FloatArray:
    """Axis-angle vector of a rotation matrix (fast path of scipy's ``as_rotvec``)."""
    c = (R[0, 0] + R[1, 1] + R[2, 2] - 1.0) * 0.5
    v = 0.5 * np.array([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    if c > 0.9999999:
        return v
    if c < -0.99:
        from scipy.spatial.transform import Rotation

        return Rotation.from_matrix(R).as_rotvec()
    angle = math.acos(c)
    return v * (angle / math.sin(angle))


def wrist_for(waypoint: Waypoint) -> FloatArray:
    """World hand-base pose that puts the waypoint's hand frame at its target."""
    if waypoint.frame == "grasp":
        return compose(waypoint.T_world_frame, invert(handbase_grasp_frame(waypoint.width)))
    return compose(waypoint.T_world_frame, invert(T_HANDBASE_FRAME[waypoint.frame]))


@dataclass
class RobotTick:
    """State after one control tick (what a recorder writes and the predicates read)."""

    index: int
    t: float
    q: FloatArray  # measured arm joints (7)
    dq: FloatArray
    T_base_flange: FloatArray  # measured
    hand_q: FloatArray  # measured canonical-order hand joints (6)
    T_base_flange_cmd: FloatArray
    hand_cmd: FloatArray
    held: str | None
    label: str


class RobotRig:
    """Robot-specific handles on a robot world: IK, servo/joint addresses, hand geoms."""

    def __init__(self, world: World) -> None:
        import mujoco

        from motiontrans.robots.kinematics import FrankaKinematics
        from motiontrans.robots.mjcf import actuator_ids, qpos_addresses

        if world.embodiment != "robot":
            raise ValueError("RobotRig needs a robot world")
        self._mj = mujoco
        self.world = world
        m = world.model
        self.kin = FrankaKinematics()
        self.arm_act = actuator_ids(m, RP.PANDA_JOINT_NAMES)
        self.hand_act = actuator_ids(m, RP.HAND_JOINT_NAMES)
        self.arm_qpos = qpos_addresses(m, RP.PANDA_JOINT_NAMES)
        self.hand_qpos = qpos_addresses(m, RP.HAND_JOINT_NAMES)
        self.arm_dof = np.array(
            [m.jnt_dofadr[mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n)] for n in RP.PANDA_JOINT_NAMES]
        )
        self.flange_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, RP.FLANGE_FRAME)
        self.hand_site = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, RP.HAND_BASE_FRAME)
        self.tip_sites = {
            f: mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_SITE, f"hand_{f}_tip") for f in RP.FINGERTIP_ORDER
        }
        self.hand_geoms = world.subtree_geoms(RP.HAND_BASE_FRAME)
        thumb = world.subtree_geoms("hand_thumb_proximal_yaw_link")
        self.thumb_geoms = thumb
        self.other_geoms = np.setdiff1d(self.hand_geoms, thumb)
        self.T_world_base = world.T_world_base
        self.T_base_world = invert(world.T_world_base)
        self._lo = np.asarray(RP.PANDA_JOINT_LOWER) + _LIMIT_MARGIN
        self._hi = np.asarray(RP.PANDA_JOINT_UPPER) - _LIMIT_MARGIN

    def site_pose(self, site: int) -> FloatArray:
        d = self.world.data
        T = np.eye(4)
        T[:3, :3] = d.site_xmat[site].reshape(3, 3)
        T[:3, 3] = d.site_xpos[site]
        return T

    def hand_base_pose(self) -> FloatArray:
        return self.site_pose(self.hand_site)

    def frame_point(self, frame: str) -> FloatArray:
        """World position of a hand frame's origin at the current state (for predicates)."""
        if frame == "tip":
            return self.world.data.site_xpos[self.tip_sites["index"]].copy()
        return compose(self.hand_base_pose(), T_HANDBASE_GRASP)[:3, 3]

    def ik(
        self, T_world_handbase: FloatArray, q0: FloatArray, iters: int = IK_ITERS
    ) -> tuple[FloatArray, float]:
        """Arm joints for a world hand-base pose: damped least squares from ``q0`` with a null-space
        pull towards ``IK_REST_Q`` (keeps the elbow up and out of the egocentric view), joint
        limits kept with a small margin. Returns (q, position error in m).

        The step is J^T (J J^T + damping I)^-1 e plus the null-space projection of the rest pull
        z, rewritten as z + J^T (J J^T + damping I)^-1 (e - J z): one 6x6 SPD solve, done with the
        CPU-independent helpers of :mod:`motiontrans.robots.portable` (no BLAS/LAPACK), so the
        recorded joints are the same bits on every machine."""
        return self._solve(T_world_handbase, q0, iters)

    def _solve(
        self, T_world_handbase: FloatArray, q0: FloatArray, iters: int, stall_above: float | None = None
    ) -> tuple[FloatArray, float]:
        """:meth:`ik`'s iterations; with ``stall_above``, stopped once the error has stalled above it."""
        target = compose(self.T_base_world, T_world_handbase)
        q = np.clip(np.asarray(q0, dtype=np.float64), self._lo, self._hi)
        err = np.inf
        errors: list[float] = []
        self.ik_iterations = 0
        for _ in range(iters):
            self.ik_iterations += 1
            current = self.kin.hand_base_pose(q)
            e = np.empty(6)
            e[:3] = target[:3, 3] - current[:3, 3]
            e[3:] = _rotvec(matmul(target[:3, :3], current[:3, :3].T))
            err = norm(e[:3])
            if err < 1e-4 and norm(e[3:]) < 1e-3:
                break
            if stall_above is not None and err > stall_above:
                errors.append(err)
                if len(errors) > IK_STALL_WINDOW and errors[-1 - IK_STALL_WINDOW] - err < IK_STALL_M:
                    break
            else:
                errors.clear()
            J = self.kin.jacobian(q)
            z = IK_NULL_GAIN * (IK_REST_Q - q)
            dq = z + matmul(J.T, solve_spd(gram(J, IK_DAMPING), e - matmul(J, z)))
            step = norm(dq)
            if step > IK_MAX_STEP:
                dq *= IK_MAX_STEP / step
            q = np.clip(q + dq, self._lo, self._hi)
        return q, err

    def reaches(
        self, T_world_handbase: FloatArray, q0: FloatArray, limit: float, iters: int = IK_FULL_ITERS
    ) -> bool:
        """Whether :meth:`ik` from ``q0`` ends within ``limit`` (m) of a hand-base pose: the same
        iterations, but given up early once the error has stalled above ``limit`` (fallen by less
        than ``IK_STALL_M`` over ``IK_STALL_WINDOW`` iterations): the damped steps have settled on
        the nearest pose they reach. An out-of-reach command is asked about every tick while a
        policy pushes against the edge of reach, and a full solve to its last iteration costs about
        100 ms (measured on the demo policy's failing rollouts: 151 full solves, 146 out of reach;
        stopped at the stall 5-7x faster, the same answer for every one)."""
        return self._solve(T_world_handbase, q0, iters, stall_above=limit)[1] <= limit

    def set_configuration(self, q_arm: FloatArray, hand_q: FloatArray) -> None:
        """Teleport the robot (reset time only) and match the servo targets."""
        from motiontrans.robots.mjcf import set_arm_q, set_hand_q

        set_arm_q(self.world.model, self.world.data, q_arm)
        set_hand_q(self.world.model, self.world.data, hand_q)
        self.world.data.qvel[:] = 0.0
        self._mj.mj_forward(self.world.model, self.world.data)


class RobotController:
    """The 20 Hz control loop of one robot world, shared by scripted demos and policy rollouts.

    Every :meth:`step` takes a command (hand-base pose in the world, or flange pose in the robot
    base via :meth:`step_flange`, plus canonical-order hand joints), solves it to arm joints by IK,
    runs the physics for one tick with interpolated servo targets and applies the grasp assist with
    :data:`~motiontrans.sim.grasp.GRASP_RULE`.
    """

    def __init__(self, rig: RobotRig, rule: GraspRule = GRASP_RULE) -> None:
        self.rig = rig
        self.rule = rule
        self.assist = GraspAssist(rig.world, rig.thumb_geoms, rig.other_geoms, rule)
        self.q_cmd = IK_REST_Q.copy()
        self.hand_cmd = np.zeros(6)
        self.tick = 0
        self.max_ik_error = 0.0
        self.last_ik_error = 0.0
        # Seconds spent in IK and in physics (the evaluator's cost breakdown; never read back into
        # the simulation, so timing cannot change a rollout).
        self.seconds = {"ik": 0.0, "physics": 0.0}

    def reset(self, T_world_handbase: FloatArray, hand_q: FloatArray, settle_s: float = 0.3) -> RobotTick:
        """Teleport the arm to a hand-base pose (IK from the rest posture), let props settle, and
        return tick 0."""
        q, err = self.rig.ik(T_world_handbase, IK_REST_Q, iters=300)
        if err > 2e-3:
            raise ValueError(f"start pose is out of reach (IK error {err:.3f} m)")
        hand = np.asarray(hand_q, dtype=np.float64).copy()
        self.rig.set_configuration(q, hand)
        world = self.rig.world
        mj = self.rig._mj
        for _ in range(round(settle_s / TIMESTEP)):
            mj.mj_step(world.model, world.data)
        mj.mj_forward(world.model, world.data)
        world.data.time = 0.0
        self.assist.reset()
        self.q_cmd, self.hand_cmd = q, hand
        self.tick = 0
        self.max_ik_error = 0.0
        self.last_ik_error = 0.0
        return self._state("start")

    def step_flange(self, T_base_flange_cmd: FloatArray, hand_cmd: FloatArray, label: str = "") -> RobotTick:
        """One tick for a commanded flange pose in the robot base (the recorded action's frame)."""
        T_world_handbase = compose(self.rig.T_world_base, T_base_flange_cmd, RP.T_FLANGE_HANDBASE)
        return self.step(T_world_handbase, hand_cmd, label)

    def step(self, T_world_handbase: FloatArray, hand_cmd: FloatArray, label: str = "") -> RobotTick:
        """One 20 Hz tick towards a commanded world hand-base pose and hand joints."""
        rig = self.rig
        mj, m, d = rig._mj, rig.world.model, rig.world.data
        t0 = time.perf_counter()
        q_new, err = rig.ik(T_world_handbase, self.q_cmd)
        t1 = time.perf_counter()
        self.seconds["ik"] += t1 - t0
        self.last_ik_error = err
        self.max_ik_error = max(self.max_ik_error, err)
        q_prev, hand_prev = self.q_cmd, self.hand_cmd
        self.q_cmd = q_new
        self.hand_cmd = RP.clip_hand_q(np.asarray(hand_cmd, dtype=np.float64))
        for c in range(1, CTRL_CHUNKS + 1):
            a = c / CTRL_CHUNKS
            d.ctrl[rig.arm_act] = (1 - a) * q_prev + a * self.q_cmd
            d.ctrl[rig.hand_act] = (1 - a) * hand_prev + a * self.hand_cmd
            mj.mj_step(m, d, SUBSTEPS // CTRL_CHUNKS)
        mj.mj_forward(m, d)  # positions of the state just reached (mj_step leaves them stale)
        self.assist.update(robot_closure(self.hand_cmd))
        self.seconds["physics"] += time.perf_counter() - t1
        self.tick += 1
        return self._state(label)

    def _state(self, label: str) -> RobotTick:
        rig, d = self.rig, self.rig.world.data
        return RobotTick(
            index=self.tick,
            t=self.tick / ROBOT_HZ,
            q=d.qpos[rig.arm_qpos].copy(),
            dq=d.qvel[rig.arm_dof].copy(),
            T_base_flange=compose(rig.T_base_world, rig.site_pose(rig.flange_site)),
            hand_q=d.qpos[rig.hand_qpos].copy(),
            T_base_flange_cmd=rig.kin.flange_pose(self.q_cmd),
            hand_cmd=self.hand_cmd.copy(),
            held=self.assist.held,
            label=label,
        )


@dataclass(frozen=True)
class RobotEpisodeResult:
    ticks: list[RobotTick]
    max_ik_error: float


def run_robot_plan(
    rig: RobotRig,
    plan: list[Waypoint],
    start: Waypoint,
    *,
    rule: GraspRule = GRASP_RULE,
    on_tick: Callable[[RobotTick], None] | None = None,
    settle_s: float = 0.3,
) -> RobotEpisodeResult:
    """Play ``plan`` from the ``start`` waypoint (the arm is teleported there at t = 0).

    The world must be reset (props placed) before. ``on_tick`` is called after every control tick,
    with the physics state at that tick (render/record there).
    """
    controller = RobotController(rig, rule)
    start_wrist = wrist_for(start)
    start_hand = robot_hand_q(start.hand)
    tick = controller.reset(start_wrist, start_hand, settle_s)
    traj: Trajectory = build_trajectory(plan, start_wrist, start_hand, wrist_for, robot_hand_q)
    n_ticks = math.ceil(traj.duration * ROBOT_HZ) + 1
    ticks: list[RobotTick] = []
    for k in range(n_ticks):
        if k > 0:
            t = k / ROBOT_HZ
            T_wrist, hand_target = traj.sample(t)
            tick = controller.step(T_wrist, hand_target, traj.label(t))
        ticks.append(tick)
        if on_tick is not None:
            on_tick(tick)
    return RobotEpisodeResult(ticks, controller.max_ik_error)
