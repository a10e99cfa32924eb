"""One simulated episode, embodiment by embodiment: seeding, arrangement (task props and clutter),
the scripted demonstration and its trace and score. Recorders render and write on top of this;
tests run it without rendering.
"""

from __future__ import annotations

import dataclasses
import hashlib
import math
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from motiontrans.human.hand import DEFAULT_SKELETON, HandSkeleton
from motiontrans.robots.portable import dot, norm
from motiontrans.sim.grasp import robot_closure
from motiontrans.sim.human_demo import HumanDemo, HumanFrame, human_closure
from motiontrans.sim.progress import ProgressReport, Trace
from motiontrans.sim.robot_demo import RobotRig, RobotTick, run_robot_plan
from motiontrans.sim.scenes import DISTRACTOR_REGION_X, DISTRACTOR_REGION_Y, Scene, light_jitter
from motiontrans.sim.tasks import STYLES, Arrangement, Plan, Task
from motiontrans.sim.world import Placement, World


def seed_text(*parts: object) -> str:
    """The text a seed is hashed from: its parts joined by "/"."""
    return "/".join(str(p) for p in parts)


def _sequence(text: str) -> np.random.SeedSequence:
    words = np.frombuffer(hashlib.sha256(text.encode()).digest(), dtype=np.uint32)
    return np.random.SeedSequence([int(w) for w in words])


def episode_seed(seed: int, *parts: object) -> np.random.SeedSequence:
    """A SeedSequence for (config seed, task, episode index, ...): stable across runs and
    platforms (hash of the text, not Python's salted ``hash``). Every seed that makes data starts
    its text with the integer config seed."""
    return _sequence(seed_text(int(seed), *parts))


# Evaluation arrangements hash texts that start with this word. A data seed's text starts with an
# integer (``episode_seed``), so no evaluation text equals a data text: the two seed sets are
# disjoint by construction, whatever the seeds and tasks.
EVALUATION_NAMESPACE = "evaluate"


def evaluation_seed(seed_set: int, *parts: object) -> np.random.SeedSequence:
    """A SeedSequence for evaluation arrangement (seed set, task, index, ...)."""
    return _sequence(seed_text(EVALUATION_NAMESPACE, int(seed_set), *parts))


def evaluation_rng(seed_set: int, *parts: object) -> np.random.Generator:
    return np.random.default_rng(evaluation_seed(seed_set, *parts))


def episode_rng(seed: int, *parts: object) -> np.random.Generator:
    return np.random.default_rng(episode_seed(seed, *parts))


def place_distractors(
    world: World, arrangement: Arrangement, rng: np.random.Generator, share: float | None = None
) -> dict[str, Placement]:
    """Clutter for one episode: with the scene's probability, 1-4 distractors well away from the task
    props and from the straight paths between them."""
    scene = world.scene
    p_clutter = scene.distractor_share if share is None else share
    out: dict[str, Placement] = {}
    if not world.distractors or rng.uniform() >= p_clutter:
        return out
    count = int(rng.integers(1, len(world.distractors) + 1))
    task_xy = [(np.array([p.x, p.y]), world.props[name].radius) for name, p in arrangement.placements.items()]
    segments = [(a, b) for i, (a, _) in enumerate(task_xy) for (b, _) in task_xy[i + 1 :]]
    for prop in world.distractors[:count]:
        for _ in range(200):
            xy = np.array([rng.uniform(*DISTRACTOR_REGION_X), rng.uniform(*DISTRACTOR_REGION_Y)])
            if any(norm(xy - c) < r + prop.radius + 0.06 for c, r in task_xy):
                continue
            if any(_segment_distance(xy, a, b) < prop.radius + 0.08 for a, b in segments):
                continue
            if any(
                norm(xy - np.array([o.x, o.y])) < prop.radius + world.props[n].radius + 0.02
                for n, o in out.items()
            ):
                continue
            out[prop.name] = Placement(float(xy[0]), float(xy[1]), float(rng.uniform(-math.pi, math.pi)))
            break
    return out


def _segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a
    s = float(np.clip(dot(p - a, ab) / max(dot(ab, ab), 1e-12), 0.0, 1.0))
    return norm(p - (a + s * ab))


@dataclass
class EpisodeOutcome:
    task: Task
    arrangement: Arrangement
    distractors: dict[str, Placement]
    trace: Trace
    report: ProgressReport
    robot_ticks: list[RobotTick] = field(default_factory=list)
    human_frames: list[HumanFrame] = field(default_factory=list)
    max_ik_error: float = 0.0


def _reset(
    world: World,
    task: Task,
    arrangement: Arrangement,
    distractors: dict[str, Placement],
    rng: np.random.Generator,
) -> None:
    world.reset({**arrangement.placements, **distractors}, light_jitter(rng, world.model.nlight))
    for joint, value in task.initial_joints.items():
        world.set_joint(joint, value)
    world.forward()


def _snapshot(world: World, task: Task) -> tuple[dict, dict, set[str]]:
    poses = {p.name: world.prop_pose(p.name) for p in task.props}
    joints = {j: world.joint(j) for j in task.joint_names}
    return poses, joints, world.touching()


# The free-motion moves of a plan: each ends where a slow, precise move (pregrasp, place, reach a
# button or a push face) begins, so an error at their end is corrected by the next move.
FREE_MOTIONS = ("approach", "transport")


def perturb_free_motions(plan: Plan, rng: np.random.Generator, sigma_m: float) -> Plan:
    """The plan with the end of every free-motion move shifted in the table plane by N(0, sigma)
    per axis (clipped at 2 sigma): the next move starts off target and corrects. Demonstrations
    with such corrections show the policy how to recover from the errors its own closed loop makes
    (as DART's noise injection does); a perfect demonstrator never leaves the ideal path, so its
    data has no state a few centimetres off it."""
    out = []
    for wp in plan.waypoints:
        if wp.label in FREE_MOTIONS:
            shift = np.clip(rng.normal(0.0, sigma_m, size=2), -2 * sigma_m, 2 * sigma_m)
            T = np.array(wp.T_world_frame, dtype=np.float64)
            T[:2, 3] += shift
            wp = dataclasses.replace(wp, T_world_frame=T)
        out.append(wp)
    return dataclasses.replace(plan, waypoints=tuple(out))


def run_robot_episode(
    world: World,
    rig: RobotRig,
    task: Task,
    rng: np.random.Generator,
    *,
    distractor_share: float | None = None,
    waypoint_noise_m: float = 0.0,
    on_tick: Callable[[RobotTick], None] | None = None,
) -> EpisodeOutcome:
    """One scripted robot episode; ``waypoint_noise_m`` > 0: with corrections
    (:func:`perturb_free_motions`; the draws come after every other, so 0 leaves the episode as it was)."""
    arrangement = task.arrange(task, rng)
    distractors = place_distractors(world, arrangement, rng, distractor_share)
    _reset(world, task, arrangement, distractors, rng)
    plan = task.plan(task, arrangement, rng, STYLES["robot"])
    if waypoint_noise_m > 0:
        plan = perturb_free_motions(plan, rng, waypoint_noise_m)
    trace = Trace(tuple(p.name for p in task.props), task.joint_names)

    def tick_cb(tick: RobotTick) -> None:
        poses, joints, touch = _snapshot(world, task)
        trace.add(
            tick.t,
            rig.frame_point("grasp"),
            rig.frame_point("tip"),
            robot_closure(tick.hand_cmd),
            tick.held,
            poses,
            joints,
            {n: n in touch for n in poses},
        )
        if on_tick is not None:
            on_tick(tick)

    result = run_robot_plan(rig, list(plan.waypoints), plan.start, on_tick=tick_cb)
    report = task.evaluate(arrangement, trace)
    return EpisodeOutcome(
        task,
        arrangement,
        distractors,
        trace,
        report,
        robot_ticks=result.ticks,
        max_ik_error=result.max_ik_error,
    )


def run_human_episode(
    world: World,
    task: Task,
    rng: np.random.Generator,
    *,
    distractor_share: float | None = None,
    on_frame: Callable[[HumanFrame], None] | None = None,
    skeleton: HandSkeleton = DEFAULT_SKELETON,
) -> EpisodeOutcome:
    """One human take; ``skeleton``: the operator's hand (its size)."""
    arrangement = task.arrange(task, rng)
    distractors = place_distractors(world, arrangement, rng, distractor_share)
    _reset(world, task, arrangement, distractors, rng)
    plan = task.plan(task, arrangement, rng, STYLES["human"])
    props = {p.name: p for p in task.props}
    demo = HumanDemo(world, props, [p for p in task.props if not p.movable], skeleton)
    traj = demo.build(plan.start, list(plan.waypoints), rng)
    trace = Trace(tuple(props), task.joint_names)

    def frame_cb(frame: HumanFrame) -> None:
        poses, joints, touch = _snapshot(world, task)
        grasp = (frame.T_world_wrist @ demo.T_wrist_grasp)[:3, 3]
        trace.add(
            frame.t,
            grasp,
            frame.hand.joint("index_tip"),
            human_closure(frame.angles),
            frame.held,
            poses,
            joints,
            {n: n in touch for n in poses},
        )
        if on_frame is not None:
            on_frame(frame)

    frames = demo.run(traj, dict(task.initial_joints), frame_cb)
    report = task.evaluate(arrangement, trace)
    return EpisodeOutcome(task, arrangement, distractors, trace, report, human_frames=frames)


def scene_world(scene: Scene, task: Task, intrinsics, with_distractors: bool = True) -> World:
    """The compiled world for a task's embodiment in a scene."""
    return World(scene, task.props, task.embodiment, intrinsics, with_distractors=with_distractors)


def untouched_trace(
    world: World, task: Task, rng: np.random.Generator, ticks: int = 20, dt: float = 0.05
) -> tuple[Arrangement, Trace]:
    """A new arrangement left alone: the hand waits at the embodiment's start point. Every
    rubric stage must be unachieved on it (the predicates' zero point)."""
    arrangement = task.arrange(task, rng)
    _reset(world, task, arrangement, {}, rng)
    start = np.asarray(STYLES[task.embodiment].start)
    trace = Trace(tuple(p.name for p in task.props), task.joint_names)
    for k in range(ticks):
        poses, joints, _ = _snapshot(world, task)
        trace.add(k * dt, start, start, 0.0, None, poses, joints, {})
    return arrangement, trace
