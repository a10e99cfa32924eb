"""``MotionTrans-v0``: the Franka + Inspire in a task's world, as a Gymnasium environment.

The same robot as the scripted robot demos: the action (absolute hand-base pose in the camera frame
+ the 6 hand joints) goes through :class:`~motiontrans.sim.robot_demo.RobotController` (IK, 20 Hz
position servos, the grasp assist with ``GRASP_RULE``). The robot's geoms collide with the table
and the props (``motiontrans.robots.mjcf``), so a command into the table stops at it.

- ``reset(seed=i)`` draws evaluation arrangement ``i`` of the env's ``seed_set`` (seeds from
  :func:`~motiontrans.sim.episode.evaluation_rng`, disjoint from every seed that made data): the
  fixed ZED's pose (as in robot sessions), the task props, clutter, lights, and the robot's start,
  the start of the scripted robot demonstration of that arrangement. ``options`` may replace the
  arrangement, the camera and the start (replay of a human session).
- ``step`` returns ``terminated`` on success (held for ``success_hold_s``), and ``truncated`` at
  the time limit (failure ``timeout``). A command out of reach (a full IK solve misses it by more
  than ``unreachable_m``) is handled as ``on_unreachable`` says (registry :data:`ON_UNREACHABLE`):
  ``clamp`` (default) sends the arm to the nearest reachable pose on the way from its last
  commanded pose to the command, and the episode goes on (``info["clamped"]``; the episode's count
  in :attr:`MotionTransEnv.unreachable_ticks`); ``stop`` ends the episode (``terminated``, failure
  ``unreachable``). The last step's ``info`` holds the rubric report.

Observation (what the robot's camera and joints give): ``image`` the raw camera frame (RGB,
``width`` x ``height``), ``wrist_pose`` the measured hand base in the camera frame (OpenCV optical,
4x4), ``hand_joints`` the measured hand joints (model radians, hardware order). Action: a 15-vector
state (position 3, rot6d 6 (first two rows), hand 6), the dataset's ``STATE_NAMES`` layout.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from scipy.spatial.transform import Rotation

import motiontrans.sim
from motiontrans.dataset.poses import pose_from_state, state_from_pose
from motiontrans.dataset.schema import HAND_SLICE, STATE_DIM
from motiontrans.errors import ConfigError
from motiontrans.geometry import FloatArray, invert
from motiontrans.registry import Registry
from motiontrans.robots import params as RP
from motiontrans.robots.portable import compose
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import evaluation_rng, place_distractors
from motiontrans.sim.grasp import robot_closure
from motiontrans.sim.motion import Trajectory, build_trajectory
from motiontrans.sim.progress import ProgressReport, Trace
from motiontrans.sim.recorders import robot_camera_pose
from motiontrans.sim.robot_demo import (
    IK_REST_Q,
    ROBOT_HZ,
    RobotController,
    RobotRig,
    RobotTick,
    robot_hand_q,
    wrist_for,
)
from motiontrans.sim.scenes import DEFAULT_SCENE, SCENES, light_jitter
from motiontrans.sim.tasks import STYLES, TASKS, Arrangement, Task
from motiontrans.sim.world import Placement, World

ENV_ID = motiontrans.sim.ENV_ID  # the id motiontrans.sim registers
FAILURE_TIMEOUT = "timeout"
FAILURE_UNREACHABLE = "unreachable"
START_TOLERANCE_M = 2e-3  # as RobotController.reset demands of a start pose
_FULL_SOLVE_ITERS = 300  # as for the start pose (RobotController.reset)
_POSITION_BOUND = 3.0  # m, camera frame: the action box (far beyond the arm's reach)
# Halvings of the way from the last commanded pose to an unreachable command (clamp): the clamped
# pose is within 1/16 of that way of the reachable boundary (a tick's way is at most the safety
# box's 2.5 cm and 0.1 rad: 1.6 mm and 0.4 deg). Each is one per-tick IK solve (IK_ITERS).
_CLAMP_BISECTIONS = 4


@dataclass(frozen=True)
class EnvConfig:
    task: str
    scene: str = DEFAULT_SCENE
    width: int = 640  # raw frame; the policy's crop scales with it (dataset.images)
    height: int = 360
    seed_set: int = 0
    max_steps: int | None = None  # None: time_limit_factor x the arrangement's scripted demo
    time_limit_factor: float = 2.0
    distractors: bool = True
    render_images: bool = True  # False: a black image (policies that do not look, fast tests)
    unreachable_m: float = 0.02
    on_unreachable: str = "clamp"  # ON_UNREACHABLE: clamp (the nearest reachable pose) | stop
    success_hold_s: float = 0.25
    settle_s: float = 0.3

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise ConfigError(f"unknown task {self.task!r} (known: {', '.join(TASKS)})")
        if self.scene not in SCENES:
            raise ConfigError(f"unknown scene {self.scene!r} (known: {', '.join(SCENES)})")
        if self.width < 16 or self.height < 16:
            raise ConfigError("width and height must be >= 16 px")
        if self.max_steps is not None and self.max_steps < 1:
            raise ConfigError("max_steps must be >= 1")
        if self.time_limit_factor <= 0:
            raise ConfigError("time_limit_factor must be positive")
        ON_UNREACHABLE.get(self.on_unreachable)  # ConfigError naming the known ones


@dataclass(frozen=True)
class Episode:
    """One reset's draw: what the arrangement is and where the robot starts."""

    task: Task
    index: int
    arrangement: Arrangement
    distractors: Mapping[str, Placement]
    T_world_camera: FloatArray
    start_wrist: FloatArray  # world hand-base pose
    start_hand: FloatArray
    trajectory: Trajectory | None  # the scripted robot demonstration (None when the start was given)
    max_steps: int
    light_scale: FloatArray = field(repr=False, default_factory=lambda: np.ones(0))

    @property
    def T_camera_world(self) -> FloatArray:  # noqa: N802 - the project's T_a_b naming
        return invert(self.T_world_camera)


def scripted_duration_s(task: Task, arrangement: Arrangement, rng: np.random.Generator) -> tuple[Any, float]:
    """(plan, duration) of the scripted robot demonstration of an arrangement (no physics)."""
    plan = task.plan(task, arrangement, rng, STYLES["robot"])
    start_wrist, start_hand = wrist_for(plan.start), robot_hand_q(plan.start.hand)
    traj = build_trajectory(list(plan.waypoints), start_wrist, start_hand, wrist_for, robot_hand_q)
    return plan, traj.duration


class MotionTransEnv(gym.Env[dict[str, np.ndarray], np.ndarray]):
    metadata = {"render_modes": ["rgb_array"], "render_fps": ROBOT_HZ}  # noqa: RUF012 - gymnasium's attribute

    def __init__(self, task: str, scene: str = DEFAULT_SCENE, render_mode: str | None = None, **options: Any):
        self.config = EnvConfig(task=task, scene=scene, **options)
        if render_mode not in (None, "rgb_array"):
            raise ConfigError(f"render_mode {render_mode!r} (supported: rgb_array)")
        self.render_mode = render_mode
        self.task = TASKS.get(task)
        c = self.config
        self.world = World(
            SCENES.get(scene),
            self.task.props,
            "robot",
            CameraIntrinsics.zed2_like(c.width, c.height),
            with_distractors=c.distractors,
        )
        self.rig = RobotRig(self.world)
        self.controller = RobotController(self.rig)
        self._renderer: Any = None
        lo, hi = np.asarray(RP.HAND_JOINT_LOWER), np.asarray(RP.HAND_JOINT_UPPER)
        self.observation_space: Any = spaces.Dict(
            {
                "image": spaces.Box(0, 255, (c.height, c.width, 3), dtype=np.uint8),
                "wrist_pose": spaces.Box(-_POSITION_BOUND, _POSITION_BOUND, (4, 4), dtype=np.float64),
                "hand_joints": spaces.Box(-math.pi, math.pi, (6,), dtype=np.float64),
            }
        )
        low = np.concatenate([np.full(3, -_POSITION_BOUND), -np.ones(6), lo])
        high = np.concatenate([np.full(3, _POSITION_BOUND), np.ones(6), hi])
        self.action_space = spaces.Box(low, high, (STATE_DIM,), dtype=np.float64)
        self.episode: Episode | None = None
        self.trace: Trace | None = None
        self.ticks: list[RobotTick] = []
        self.seconds = {"render": 0.0, "ik": 0.0, "physics": 0.0, "trace": 0.0}
        self._steps = 0
        self._success_run = 0
        self._image: np.ndarray | None = None
        self._last_image: np.ndarray | None = None
        self._done = False
        self.unreachable_ticks = 0  # this episode's ticks whose command was out of reach (clamped)
        # The world hand-base pose the arm was last sent to (the command, or its clamp; None
        # before the first step): what a real arm reports as its commanded pose.
        self.T_world_sent: FloatArray | None = None
        self._reach_s = 0.0  # the clamp's own IK (in seconds["ik"])
        # True: the next observations repeat the last rendered frame instead of rendering (a
        # policy that looks only when it plans; rendering is most of a step's cost).
        self.skip_render = False

    # -- reset --------------------------------------------------------------------------------
    def draw(self, index: int, options: Mapping[str, Any] | None = None) -> Episode:
        """The episode of evaluation arrangement ``index`` (a pure function of the seed set, task
        and index, so every worker draws the same). ``options``: ``arrangement``, ``distractors``,
        ``T_world_camera``, ``start`` (world hand-base pose, hand joints) and ``max_steps``
        replace the drawn ones."""
        opts = dict(options or {})
        c, task = self.config, self.task
        rng = evaluation_rng(c.seed_set, task.name, index)
        # Same order of draws as a recorded robot session: camera, arrangement, clutter, lights, plan.
        T_world_camera = robot_camera_pose(rng)
        arrangement = task.arrange(task, rng)
        distractors = place_distractors(self.world, arrangement, rng) if self.world.distractors else {}
        lights = light_jitter(rng, self.world.model.nlight)
        plan, duration = scripted_duration_s(task, arrangement, rng)
        trajectory: Trajectory | None = None
        if "arrangement" in opts or "start" in opts:
            arrangement = opts.get("arrangement", arrangement)
            distractors = opts.get("distractors", {})
        if "start" in opts:
            start_wrist, start_hand = (np.asarray(v, dtype=np.float64) for v in opts["start"])
        else:
            if "arrangement" in opts:
                plan, duration = scripted_duration_s(task, arrangement, rng)
            start_wrist, start_hand = wrist_for(plan.start), robot_hand_q(plan.start.hand)
            trajectory = build_trajectory(
                list(plan.waypoints), start_wrist, start_hand, wrist_for, robot_hand_q
            )
        T_world_camera = np.asarray(opts.get("T_world_camera", T_world_camera), dtype=np.float64)
        max_steps = opts.get("max_steps", c.max_steps)
        if max_steps is None:
            max_steps = math.ceil(c.time_limit_factor * duration * ROBOT_HZ)
        return Episode(
            task,
            index,
            arrangement,
            dict(distractors),
            T_world_camera,
            start_wrist,
            start_hand,
            trajectory,
            int(max_steps),
            np.asarray(lights, dtype=np.float64),
        )

    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
        super().reset(seed=seed)
        index = int(seed) if seed is not None else int(self.np_random.integers(2**31))
        episode = self.draw(index, options)
        world, task = self.world, self.task
        world.set_camera_pose(episode.T_world_camera)
        world.reset({**episode.arrangement.placements, **episode.distractors}, episode.light_scale)
        for joint, value in task.initial_joints.items():
            world.set_joint(joint, value)
        world.forward()
        # Out of reach start (a replayed human session can start there): the domain error names it.
        tick = self.controller.reset(episode.start_wrist, episode.start_hand, self.config.settle_s)
        self.episode = episode
        self.trace = Trace(tuple(p.name for p in task.props), task.joint_names)
        self.ticks = [tick]
        self.seconds = {"render": 0.0, "ik": 0.0, "physics": 0.0, "trace": 0.0}
        self.controller.seconds = {"ik": 0.0, "physics": 0.0}
        self._steps = 0
        self._success_run = 0
        self._done = False
        self.unreachable_ticks = 0
        self.T_world_sent = None
        self._reach_s = 0.0
        self._last_image = None
        self._record(tick)
        return self._observation(), {"episode": episode, "max_steps": episode.max_steps}

    # -- step ---------------------------------------------------------------------------------
    def step(self, action: np.ndarray) -> tuple[dict[str, np.ndarray], float, bool, bool, dict[str, Any]]:
        if self.episode is None or self.trace is None:
            raise RuntimeError("call reset() before step()")
        if self._done:
            raise RuntimeError("the episode has ended: call reset()")
        state = np.asarray(action, dtype=np.float64).reshape(STATE_DIM)
        T_world_handbase = self.episode.T_world_camera @ pose_from_state(state)
        handling = ON_UNREACHABLE.get(self.config.on_unreachable)
        sent, clamped = handling.target(self, T_world_handbase)
        self.unreachable_ticks += clamped
        self.T_world_sent = sent
        tick = self.controller.step(sent, state[HAND_SLICE])
        self._steps += 1
        self.ticks.append(tick)
        self._record(tick)
        success = self._success_held()
        unreachable = handling.ends(self, T_world_handbase)
        terminated = success or unreachable
        truncated = not terminated and self._steps >= self.episode.max_steps
        info: dict[str, Any] = {"ik_error_m": self.controller.last_ik_error, "clamped": clamped}
        if terminated or truncated:
            self._done = True
            failure = "" if success else (FAILURE_UNREACHABLE if unreachable else FAILURE_TIMEOUT)
            report = self.report()
            info.update(
                failure=failure,
                report=report,
                success=success,
                score=report.score,
                steps=self._steps,
                unreachable_ticks=self.unreachable_ticks,
            )
        return self._observation(), float(success), terminated, truncated, info

    def report(self) -> ProgressReport:
        """The rubric report of the trace so far; success is the held success ``step`` decides."""
        assert self.episode is not None and self.trace is not None
        stages = self.task.evaluate(self.episode.arrangement, self.trace).stages
        return ProgressReport(stages, self._success_run >= self._hold_ticks)

    def reachable(self, T_world_handbase: FloatArray) -> bool:
        """Whether the arm can start at a hand-base pose (the start pose's IK tolerance)."""
        return self.rig.ik(T_world_handbase, IK_REST_Q, iters=_FULL_SOLVE_ITERS)[1] <= START_TOLERANCE_M

    def _unreachable(self, T_world_handbase: FloatArray) -> bool:
        """After a step (``stop``): whether its command was out of reach."""
        if self.controller.last_ik_error <= self.config.unreachable_m:
            return False
        return self._out_of_reach(T_world_handbase, self.controller.q_cmd)

    def _out_of_reach(self, T_world_handbase: FloatArray, q: FloatArray) -> bool:
        """The per-tick IK (warm-started, a few iterations) may lag behind a far jump of the
        command; only a command that a full solve cannot reach either, from posture ``q`` nor from
        the rest posture, is out of reach."""
        limit = self.config.unreachable_m
        for q0 in (q, IK_REST_Q):
            if self.rig.reaches(T_world_handbase, q0, limit, iters=_FULL_SOLVE_ITERS):
                return False
        return True

    def nearest_reachable(self, T_world_handbase: FloatArray) -> tuple[FloatArray, bool]:
        """Before a step (``clamp``): the pose to send for a commanded world hand-base pose, and
        whether it was out of reach. Out of reach, the controller's own IK would chase it to
        wherever its damped steps wander (joint jumps of radians a tick, never settling), so the
        arm is sent instead to the last reachable pose on the way there from its commanded pose
        (position linear, orientation slerp; bisected): exactly the pose of that pose's IK
        solution. Out of reach here: the per-tick solve and a full solve from the current posture
        miss (a solution only from the rest posture is another arm posture, a jump of its own);
        a command that the per-tick solve lags behind is sent as it is."""
        t0 = time.perf_counter()
        try:
            q = self.controller.q_cmd
            limit = self.config.unreachable_m
            # the controller's own per-tick solve (deterministic: the step repeats it), then a full one
            if self.rig.ik(T_world_handbase, q)[1] <= limit:
                return T_world_handbase, False
            if self.rig.reaches(T_world_handbase, q, limit, iters=_FULL_SOLVE_ITERS):
                return T_world_handbase, False
            T_from = compose(self.rig.T_world_base, self.rig.kin.hand_base_pose(q))
            turn = Rotation.from_matrix(T_from[:3, :3].T @ T_world_handbase[:3, :3]).as_rotvec()
            q_best, lo, hi = q, 0.0, 1.0
            for _ in range(_CLAMP_BISECTIONS):
                mid = 0.5 * (lo + hi)
                T_mid = np.eye(4)
                T_mid[:3, 3] = (1 - mid) * T_from[:3, 3] + mid * T_world_handbase[:3, 3]
                T_mid[:3, :3] = T_from[:3, :3] @ Rotation.from_rotvec(mid * turn).as_matrix()
                q_mid, err = self.rig.ik(T_mid, q_best)
                if err <= limit:
                    q_best, lo = q_mid, mid
                else:
                    hi = mid
            return compose(self.rig.T_world_base, self.rig.kin.hand_base_pose(q_best)), True
        finally:
            self._reach_s += time.perf_counter() - t0

    @property
    def _hold_ticks(self) -> int:
        return max(1, round(self.config.success_hold_s * ROBOT_HZ))

    def _success_held(self) -> bool:
        assert self.episode is not None and self.trace is not None
        ok = self.task.success(self.task, self.episode.arrangement, self.trace)
        self._success_run = self._success_run + 1 if ok else 0
        return self._success_run >= self._hold_ticks

    def _record(self, tick: RobotTick) -> None:
        t0 = time.perf_counter()
        world, rig = self.world, self.rig
        assert self.trace is not None
        task = self.task
        touch = world.touching()
        self.trace.add(
            tick.t,
            rig.frame_point("grasp"),
            rig.frame_point("tip"),
            robot_closure(tick.hand_cmd),
            tick.held,
            {p.name: world.prop_pose(p.name) for p in task.props},
            {j: world.joint(j) for j in task.joint_names},
            {p.name: p.name in touch for p in task.props},
        )
        self.seconds["trace"] += time.perf_counter() - t0
        self.seconds["ik"] = self.controller.seconds["ik"] + self._reach_s
        self.seconds["physics"] = self.controller.seconds["physics"]
        self._image = None

    # -- observation ----------------------------------------------------------------------------
    def wrist_state(self) -> FloatArray:
        """The measured hand base in the camera frame + measured hand joints, as a 15-vector."""
        return state_from_pose(self._wrist_pose(), self.ticks[-1].hand_q)

    def wrist_pose(self) -> FloatArray:
        """The measured hand base in the camera frame (4, 4)."""
        return self._wrist_pose()

    def commanded_wrist_pose(self) -> FloatArray | None:
        """The hand-base pose the arm was last sent to (after the clamp), camera frame; None
        before the first step."""
        if self.T_world_sent is None:
            return None
        assert self.episode is not None
        return self.episode.T_camera_world @ self.T_world_sent

    def _wrist_pose(self) -> FloatArray:
        assert self.episode is not None
        return self.episode.T_camera_world @ self.rig.hand_base_pose()

    def fresh_frame(self) -> np.ndarray:
        """The current frame, rendered now whatever ``skip_render`` says."""
        skip, self.skip_render = self.skip_render, False
        try:
            return self._frame()
        finally:
            self.skip_render = skip

    def _frame(self) -> np.ndarray:
        if self._image is None and self.skip_render and self._last_image is not None:
            return self._last_image
        if self._image is None:
            c = self.config
            if not c.render_images:
                self._image = np.zeros((c.height, c.width, 3), dtype=np.uint8)
            else:
                from motiontrans.sim.render import EgoRenderer

                t0 = time.perf_counter()
                if self._renderer is None:
                    self._renderer = EgoRenderer(self.world)
                self.world.update_camera()
                self._image = self._renderer.rgb().copy()
                self.seconds["render"] += time.perf_counter() - t0
            self._last_image = self._image
        return self._image

    def _observation(self) -> dict[str, np.ndarray]:
        return {
            "image": self._frame(),
            "wrist_pose": self._wrist_pose(),
            "hand_joints": np.clip(self.ticks[-1].hand_q, -math.pi, math.pi),
        }

    def render(self) -> np.ndarray | None:
        return self._frame() if self.render_mode == "rgb_array" else None

    def close(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
        super().close()


@dataclass(frozen=True)
class UnreachableHandling:
    """What ``step`` does with a command out of reach: ``target`` before the step (the pose sent,
    whether it was clamped), ``ends`` after it (whether the episode ends, failure unreachable)."""

    target: Callable[[MotionTransEnv, FloatArray], tuple[FloatArray, bool]]
    ends: Callable[[MotionTransEnv, FloatArray], bool]


ON_UNREACHABLE: Registry[UnreachableHandling] = Registry("on_unreachable")
ON_UNREACHABLE.add("clamp", UnreachableHandling(MotionTransEnv.nearest_reachable, lambda env, T: False))
# The command goes to the controller as it is (its IK chases it), and the episode ends after the tick.
ON_UNREACHABLE.add("stop", UnreachableHandling(lambda env, T: (T, False), MotionTransEnv._unreachable))
