"""The task registry: the paper's human and robot tasks, rebuilt from primitive props.

Each :class:`Task` has the paper's name (snake_case), its prompt exactly as in the paper's task
tables, the embodiment that demonstrates it (human and robot tasks never overlap, as in the paper),
an arrangement randomiser, a scripted demonstrator (an embodiment-neutral plan, see
:mod:`motiontrans.sim.motion`) and its Motion-Progress rubric. Human-task rubrics follow the
paper's table; robot tasks, which have no published rubric, get analogous ones (pick-place:
reach 1, grasp 2, reach-put 2, put 2, good put height 1; press/push: reach 2, contact 2, progress
2, finish 2). Predicates read only the :class:`~motiontrans.sim.progress.Trace`, never the
demonstrator, so a policy rollout is scored the same way.

The mechanism-study set is here: robot ``bread_pad`` (pad 0.3 cm high), robot ``bread_platform``
(20.7 cm), human ``bread_bucket`` (bucket 15.3 cm), robot ``mango_bowl`` and ``capybara_ppad``,
human ``banana_plate`` and ``toy_bear_box``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.registry import Registry
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import ProgressReport, Stage, Trace, check_rubric, score
from motiontrans.sim.world import Placement

TaskEmbodiment = Literal["human", "robot"]

# Workspace where task props are placed (world frame, see scenes.py).
WORK_X = (0.40, 0.62)
WORK_Y = (-0.20, 0.22)
# Distance at which "show reach-..." counts: the hand came this close to what it reaches for.
REACH_DISTANCE = 0.08


# ----------------------------------------------------------------------------------------------
# Styles: how each embodiment holds its hand (the plan is otherwise the same)
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Style:
    embodiment: TaskEmbodiment
    grasp_pitch: float  # fingers below horizontal (rad) for top grasps
    press_pitch: float  # for pressing with the index fingertip
    yaw_bias: float  # fingers' heading offset (rad); a right hand reaches slightly leftwards
    speed: float  # free motion, m/s at robot pace
    slow_speed: float  # final approach / placing, m/s at robot pace
    start: tuple[float, float, float]  # grasp-frame start position


ROBOT_STYLE = Style("robot", 0.95, 1.15, 0.0, 0.17, 0.07, (0.42, -0.18, 0.24))
HUMAN_STYLE = Style("human", 0.4, 0.75, 0.15, 0.17, 0.07, (0.33, -0.2, 0.16))
STYLES = {"robot": ROBOT_STYLE, "human": HUMAN_STYLE}


# ----------------------------------------------------------------------------------------------
# Task
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Arrangement:
    placements: Mapping[str, Placement]
    params: Mapping[str, float] = field(default_factory=dict)


@dataclass(frozen=True)
class Plan:
    start: Waypoint
    waypoints: tuple[Waypoint, ...]


@dataclass(frozen=True)
class Task:
    name: str
    title: str
    prompt: str
    embodiment: TaskEmbodiment
    skill: str  # "pick_place", "press", "push", "articulate", "pour", "unplug"
    props: tuple[P.Prop, ...]
    rubric: tuple[Stage, ...]
    arrange: Callable[[Task, np.random.Generator], Arrangement]
    plan: Callable[[Task, Arrangement, np.random.Generator, Style], Plan]
    stages: Callable[[Task, Arrangement, Trace], dict[str, bool]]
    success: Callable[[Task, Arrangement, Trace], bool]
    roles: Mapping[str, str] = field(default_factory=dict)  # role -> prop name ("object", "target")
    initial_joints: Mapping[str, float] = field(default_factory=dict)

    def prop(self, role_or_name: str) -> P.Prop:
        name = self.roles.get(role_or_name, role_or_name)
        for prop in self.props:
            if prop.name == name:
                return prop
        raise KeyError(f"task {self.name}: no prop {role_or_name!r}")

    @property
    def joint_names(self) -> tuple[str, ...]:
        return tuple(j for p in self.props for j in p.joints)

    def evaluate(self, arrangement: Arrangement, trace: Trace) -> ProgressReport:
        """Motion Progress Score and success of an episode trace."""
        return score(
            self.rubric, self.stages(self, arrangement, trace), self.success(self, arrangement, trace)
        )


TASKS: Registry[Task] = Registry("task")


def register(task: Task) -> Task:
    check_rubric(task.rubric)
    TASKS.add(task.name, task)
    return task


def tasks_for(embodiment: str) -> list[str]:
    return [name for name in TASKS if TASKS.get(name).embodiment == embodiment]


# ----------------------------------------------------------------------------------------------
# Arrangement helpers
# ----------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Slot:
    prop: str
    radius: float
    x: tuple[float, float]
    y: tuple[float, float]
    yaw: tuple[float, float] = (-math.pi, math.pi)


def sample_slots(
    rng: np.random.Generator, slots: Sequence[Slot], gap: float = 0.03, tries: int = 2000
) -> dict[str, Placement]:
    """Rejection-sample non-overlapping placements (deterministic for a given generator state)."""
    for _ in range(tries):
        out: dict[str, Placement] = {}
        ok = True
        for slot in slots:
            x = rng.uniform(*slot.x)
            y = rng.uniform(*slot.y)
            yaw = rng.uniform(*slot.yaw)
            for other_name, other in out.items():
                other_r = next(s.radius for s in slots if s.prop == other_name)
                if math.hypot(x - other.x, y - other.y) < slot.radius + other_r + gap:
                    ok = False
                    break
            if not ok:
                break
            out[slot.prop] = Placement(x, y, yaw)
        if ok:
            return out
    raise RuntimeError("could not place the task props without overlap")


def _sides(rng: np.random.Generator) -> tuple[tuple[float, float], tuple[float, float]]:
    """Y ranges for (object, target): object on the right and target on the left, or mirrored."""
    right, left = (WORK_Y[0], -0.02), (0.02, WORK_Y[1])
    return (right, left) if rng.uniform() < 0.5 else (left, right)


def grasp_yaw(object_yaw: float, symmetric: bool, rng: np.random.Generator, style: Style) -> float:
    """Finger heading for a top grasp: across an elongated object's long axis (its local x), the
    one of the two choices closest to straight ahead; any heading for round objects."""
    base = style.yaw_bias + rng.normal(0.0, 0.06)
    if symmetric:
        return base
    yaw = object_yaw + math.pi / 2.0
    yaw = (yaw - base + math.pi / 2.0) % math.pi - math.pi / 2.0 + base
    return yaw


def _xy(placement: Placement) -> FloatArray:
    return np.array([placement.x, placement.y])


# ----------------------------------------------------------------------------------------------
# Generic predicates
# ----------------------------------------------------------------------------------------------
def min_distance(points: FloatArray, target: FloatArray) -> float:
    return float(np.min(np.linalg.norm(points - target, axis=1))) if len(points) else math.inf


def lifted_while_held(trace: Trace, obj: str, rest_z: float, height: float) -> bool:
    held = trace.held_mask(obj)
    return bool(np.any(held & (trace.pos(obj)[:, 2] > rest_z + height)))


def horizontal_distance(points: FloatArray, centre: FloatArray) -> FloatArray:
    return np.linalg.norm(points[:, :2] - np.asarray(centre)[:2], axis=1)


def object_bottom(obj: P.Prop, T: FloatArray) -> float:
    """Height of an object's lowest point, estimated from its pose: the centre of its bounding
    height minus half that height (exact when upright; right for a rolled round object too)."""
    centre = np.asarray(T) @ np.array([0.0, 0.0, obj.height / 2.0, 1.0])
    return float(centre[2] - obj.height / 2.0)


def tilt(trace: Trace, prop: str) -> FloatArray:
    """(N,) angle (rad) between the prop's +z axis and world up."""
    return np.arccos(np.clip(trace.up(prop)[:, 2], -1.0, 1.0))


def final_rest_on(
    trace: Trace, obj: P.Prop, target: P.Prop, target_place: Placement, radius_factor: float = 1.0
) -> bool:
    """The object ends released, within the target's inner region, at a resting height: on a
    support (pad, platform, plate), lying on it; in a container, anywhere below its rim (a long
    object may lean on the wall)."""
    if len(trace) == 0 or trace.held[-1] == obj.name:
        return False
    p = trace.pos(obj.name)[-1]
    top = target.rim_z + 0.01 if _target_kind(target) == "container" else target.support_z + 0.05
    inside = bool(target.inside(_pxy(target_place), p[None, :2], radius_factor)[0])
    return inside and target.support_z - 0.02 <= p[2] <= top


def _pxy(place: Placement) -> tuple[float, float, float]:
    return (place.x, place.y, place.yaw)


# ----------------------------------------------------------------------------------------------
# Pick and place
# ----------------------------------------------------------------------------------------------
PICK_PLACE_RUBRICS: dict[str, tuple[Stage, ...]] = {
    # paper rubric "Bread-Bucket"
    "bucket": (
        Stage("reach_grasp", 1, "show reach-grasp"),
        Stage("grasp", 1, "successful grasp"),
        Stage("reach_put", 2, "show reach-put"),
        Stage("put", 2, "successful put"),
        Stage("put_height", 2, "good put height"),
    ),
    # paper rubric "Banana-Plate" / "Orange-Bucket"; also the robot pick-place analogue
    "plate": (
        Stage("reach_grasp", 1, "show reach-grasp"),
        Stage("grasp", 2, "successful grasp"),
        Stage("reach_put", 2, "show reach-put"),
        Stage("put", 2, "successful put"),
        Stage("put_height", 1, "good put height"),
    ),
    # paper rubric "Toy Bear-Box"
    "box": (
        Stage("reach_grasp", 2, "show reach-grasp"),
        Stage("grasp", 2, "successful grasp"),
        Stage("reach_put", 2, "show reach-put"),
        Stage("put", 1, "successful put"),
        Stage("put_position", 1, "good put position"),
    ),
    # paper rubric "Mango-Bowl (Bypass)"
    "bypass": (
        Stage("reach_grasp", 1, "show reach-grasp"),
        Stage("grasp", 1, "successful grasp"),
        Stage("show_bypass", 2, "show bypassing"),
        Stage("bypass", 2, "successful bypassing"),
        Stage("reach_put", 1, "show reach-put"),
        Stage("put", 1, "successful put"),
    ),
    # paper rubric "Mango-Bowl (Lifting)"
    "lift": (
        Stage("reach_grasp", 1, "show reach-grasp"),
        Stage("grasp", 1, "successful grasp"),
        Stage("show_lift", 1, "show lifting"),
        Stage("lift", 2, "successful lifting"),
        Stage("show_down_put", 2, "show down-putting"),
        Stage("put", 1, "successful put"),
    ),
}

# "Good put height": at the release, the object's bottom is this far above a container's rim (a
# gentle drop, not from high up and not jammed against the rim) or above a support's surface (set
# down, not dropped).
PUT_HEIGHT_RANGE = {"container": (-0.01, 0.08), "support": (-0.015, 0.05)}


@dataclass(frozen=True)
class PickPlaceSpec:
    obj: P.Prop
    target: P.Prop
    mode: str  # "place" (set down on a support) or "drop" (release above a container's rim)
    obstacle: P.Prop | None = None
    obstacle_mode: str = ""  # "bypass" or "lift"
    symmetric: bool = False  # grasp heading free (round objects)
    object_yaw: tuple[float, float] = (-math.pi, math.pi)
    grasp_amount: float = 0.62
    # "left"/"right": keep the target on that side of the workspace (a robot arm reaching across a
    # tall target would hit it); "any": either side.
    target_side: str = "any"


_PICK_SPECS: dict[str, PickPlaceSpec] = {}


def _target_kind(target: P.Prop) -> str:
    return "container" if target.rim_z - target.support_z > 0.02 else "support"


def pick_place_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    spec = _PICK_SPECS[task.name]
    if spec.obstacle is not None:
        # object, obstacle and target in a row across the table (the obstacle in between)
        side = 1.0 if rng.uniform() < 0.5 else -1.0
        x0 = rng.uniform(0.44, 0.56)
        obj_p = Placement(
            x0 + rng.uniform(-0.03, 0.03), -side * rng.uniform(0.19, 0.23), rng.uniform(*spec.object_yaw)
        )
        tgt_p = Placement(
            x0 + rng.uniform(-0.03, 0.03), side * rng.uniform(0.17, 0.21), rng.uniform(-math.pi, math.pi)
        )
        mid = 0.5 * (_xy(obj_p) + _xy(tgt_p))
        obs_p = Placement(
            mid[0] + rng.uniform(-0.015, 0.015),
            mid[1] + rng.uniform(-0.015, 0.015),
            rng.uniform(-math.pi, math.pi),
        )
        return Arrangement(
            {spec.obj.name: obj_p, spec.target.name: tgt_p, spec.obstacle.name: obs_p}, {"side": side}
        )
    obj_y, tgt_y = _sides(rng)
    if (spec.target_side == "left" and tgt_y[0] < 0) or (spec.target_side == "right" and tgt_y[0] > 0):
        obj_y, tgt_y = tgt_y, obj_y
    slots = [
        Slot(spec.target.name, spec.target.radius, WORK_X, tgt_y),
        Slot(spec.obj.name, spec.obj.radius, WORK_X, obj_y, spec.object_yaw),
    ]
    return Arrangement(sample_slots(rng, slots))


def _start_waypoint(style: Style, rng: np.random.Generator) -> Waypoint:
    p = np.asarray(style.start) + rng.uniform(-0.02, 0.02, size=3)
    return Waypoint(pose(grasp_rotation(style.yaw_bias, style.grasp_pitch), p), OPEN, 0.0, "start")


def pick_place_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    spec = _PICK_SPECS[task.name]
    obj, target = spec.obj, spec.target
    op, tp = arr.placements[obj.name], arr.placements[target.name]
    start = _start_waypoint(style, rng)
    pitch = style.grasp_pitch + rng.normal(0.0, 0.03)
    yaw = grasp_yaw(op.yaw, spec.symmetric, rng, style)
    R = grasp_rotation(yaw, pitch)
    noise = rng.normal(0.0, 0.003, size=3) if style.embodiment == "human" else np.zeros(3)
    g = np.array([op.x, op.y, obj.grasp_z]) + noise
    hand_closed = HandPose("grasp", spec.grasp_amount)
    obj_bottom = obj.grasp_z  # grasp point height above the object's bottom
    clear = target.rim_z + obj_bottom + 0.05
    if spec.obstacle is not None and spec.obstacle_mode == "lift":
        clear = max(clear, spec.obstacle.height + obj_bottom + 0.05)
    lift_z = max(g[2] + 0.1, clear)
    kind = _target_kind(target)
    dropping = spec.mode == "drop" or kind == "container"
    if dropping:
        place_z = target.rim_z + obj_bottom + 0.025 + rng.uniform(0.0, 0.015)
    else:
        place_z = target.support_z + obj_bottom + 0.008
    place_xy = np.array([tp.x, tp.y]) + rng.normal(0.0, 0.008, size=2)
    above_place = np.array([*place_xy, max(lift_z, place_z + 0.05)])
    place = np.array([*place_xy, place_z])
    pre = g + np.array([0.0, 0.0, 0.09])
    lift = np.array([g[0], g[1], lift_z])
    wd = obj.grasp_width
    wps: list[Waypoint] = [
        Waypoint(
            pose(R, pre),
            HandPose("open", 0.8),
            travel_time(start.T_world_frame[:3, 3], pre, style.speed, 1.2),
            "approach",
            width=wd,
        ),
        Waypoint(
            pose(R, g),
            HandPose("open", 1.0),
            travel_time(pre, g, style.slow_speed, 0.9),
            "pregrasp",
            width=wd,
        ),
        Waypoint(pose(R, g), hand_closed, 1.0, "grasp", hold=0.3, event="attach", prop=obj.name, width=wd),
        Waypoint(pose(R, lift), hand_closed, travel_time(g, lift, 0.1, 0.9), "lift", width=wd),
    ]
    if spec.obstacle is not None and spec.obstacle_mode == "bypass":
        # go around the obstacle on its far side, at low height
        ob = arr.placements[spec.obstacle.name]
        via_xy = np.array([ob.x + spec.obstacle.radius + obj.radius + 0.05, ob.y])
        via = np.array([*via_xy, lift_z])
        wps.append(
            Waypoint(pose(R, via), hand_closed, travel_time(lift, via, style.speed, 1.0), "bypass", width=wd)
        )
        prev = via
    else:
        prev = lift
    wps += [
        Waypoint(
            pose(R, above_place),
            hand_closed,
            travel_time(prev, above_place, style.speed, 1.2),
            "transport",
            width=wd,
        ),
        Waypoint(
            pose(R, place),
            hand_closed,
            travel_time(above_place, place, style.slow_speed, 0.6),
            "place",
            hold=0.2,
            width=wd,
        ),
        # set down on a support: open the fingers but keep the thumb under the palm (a thumb swinging
        # out would knock the object off); drop into a container: open the whole hand
        Waypoint(
            pose(R, place),
            OPEN if dropping else HandPose("open", 1.0),
            0.6,
            "release",
            event="release",
            prop=obj.name,
            hold=0.4,
            width=wd,
        ),
    ]
    wps.append(_retreat(place, R, style, start))
    return Plan(start, tuple(wps))


def _retreat(p: FloatArray, R: FloatArray, style: Style, start: Waypoint, frame: str = "grasp") -> Waypoint:
    """Move away after the task: the robot slides its fingers back out along their length and
    lifts; a person brings the hand back towards where it started (down and to the right)."""
    if style.embodiment == "human":
        target = 0.5 * (np.asarray(p) + start.T_world_frame[:3, 3]) + np.array([-0.05, -0.05, 0.0])
        target[2] = max(target[2], p[2] + 0.03)
        R = start.T_world_frame[:3, :3]
    else:
        target = np.asarray(p) - 0.07 * R[:, 0] + np.array([-0.03, 0.0, 0.08])
    return Waypoint(
        pose(R, target), OPEN, travel_time(p, target, style.speed, 1.0), "retreat", frame=frame, hold=0.3
    )


def pick_place_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    spec = _PICK_SPECS[task.name]
    obj, target = spec.obj, spec.target
    op, tp = arr.placements[obj.name], arr.placements[target.name]
    if len(trace) == 0:
        return {}
    held = trace.held_mask(obj.name)
    opos = trace.pos(obj.name)
    out: dict[str, bool] = {}
    obj_grasp_point = np.array([op.x, op.y, obj.grasp_z])
    out["reach_grasp"] = min_distance(trace.grasp(), obj_grasp_point) <= REACH_DISTANCE
    out["grasp"] = lifted_while_held(trace, obj.name, 0.0, 0.02)
    near_target = target.inside(_pxy(tp), opos[:, :2], margin=0.06)
    out["reach_put"] = bool(np.any(held & near_target))
    out["put"] = final_rest_on(trace, obj, target, tp)
    release = trace.release_index(obj.name)
    if release is not None:
        bottom = object_bottom(obj, trace.poses[obj.name][release - 1])
        kind = _target_kind(target)
        lo, hi = PUT_HEIGHT_RANGE[kind]
        reference = target.rim_z if kind == "container" else target.support_z
        over = bool(target.inside(_pxy(tp), opos[release - 1 : release, :2])[0])
        out["put_height"] = bool(over and lo <= bottom - reference <= hi)
    else:
        out["put_height"] = False
    out["put_position"] = out["put"] and bool(target.inside(_pxy(tp), opos[-1:, :2], scale=0.6)[0])
    if spec.obstacle is not None:
        ob = arr.placements[spec.obstacle.name]
        obs = spec.obstacle
        d_obs = horizontal_distance(opos, (ob.x, ob.y))
        bottom = opos[:, 2]
        start_xy, end_xy = _xy(op), _xy(tp)
        line = end_xy - start_xy
        normal = np.array([-line[1], line[0]]) / np.linalg.norm(line)
        lateral = np.abs((opos[:, :2] - start_xy) @ normal)
        crossing = held & (d_obs <= obs.radius + obj.radius * 0.5)
        out["show_bypass"] = bool(np.any(held & (lateral >= obs.radius)))
        collided = np.any(held & (d_obs < obs.radius + 0.01) & (bottom < obs.height))
        out["bypass"] = bool(out["show_bypass"] and not collided and out["reach_put"])
        out["show_lift"] = lifted_while_held(trace, obj.name, 0.0, 0.08)
        passed_over = np.any(crossing)
        out["lift"] = bool(passed_over and np.all(bottom[crossing] >= obs.height + 0.005))
        # after passing the obstacle, the held object comes down towards the target
        idx = np.flatnonzero(crossing)
        if len(idx):
            after = slice(int(idx[-1]), len(trace))
            heights = bottom[after][held[after]]
            out["show_down_put"] = bool(len(heights) and heights.max() - heights.min() >= 0.03)
        else:
            out["show_down_put"] = False
    return out


def pick_place_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    spec = _PICK_SPECS[task.name]
    return final_rest_on(trace, spec.obj, spec.target, arr.placements[spec.target.name])


def pick_place_task(
    name: str, title: str, prompt: str, embodiment: TaskEmbodiment, spec: PickPlaceSpec, rubric: str
) -> Task:
    _PICK_SPECS[name] = spec
    props = [spec.obj, spec.target] + ([spec.obstacle] if spec.obstacle is not None else [])
    roles = {"object": spec.obj.name, "target": spec.target.name}
    if spec.obstacle is not None:
        roles["obstacle"] = spec.obstacle.name
    return register(
        Task(
            name=name,
            title=title,
            prompt=prompt,
            embodiment=embodiment,
            skill="pick_place",
            props=tuple(props),
            rubric=PICK_PLACE_RUBRICS[rubric],
            arrange=pick_place_arrange,
            plan=pick_place_plan,
            stages=pick_place_stages,
            success=pick_place_success,
            roles=roles,
        )
    )


# ----------------------------------------------------------------------------------------------
# Pressing (stapler, mouse, dice) and closing the laptop
# ----------------------------------------------------------------------------------------------
def _world_point(place: Placement, local: Sequence[float]) -> FloatArray:
    return (place.matrix() @ np.array([*local, 1.0]))[:3]


def _single_prop_arrange(
    prop_name: str, radius: float, x: tuple[float, float], y: tuple[float, float], yaw: tuple[float, float]
) -> Callable[[Task, np.random.Generator], Arrangement]:
    def arrange(task: Task, rng: np.random.Generator) -> Arrangement:
        return Arrangement(sample_slots(rng, [Slot(prop_name, radius, x, y, yaw)]))

    return arrange


def _press_plan(
    prop: str,
    press_local: Sequence[float],
    depth: float,
    joint: str,
    pressed_value: float,
    released_value: float | None,
) -> Callable[[Task, Arrangement, np.random.Generator, Style], Plan]:
    """Point with the index finger, press ``depth`` below the press point, come back up."""

    def plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
        place = arr.placements[prop]
        start = _start_waypoint(style, rng)
        target = _world_point(place, press_local)
        R = grasp_rotation(style.yaw_bias + rng.normal(0.0, 0.05), style.press_pitch + rng.normal(0.0, 0.03))
        point = HandPose("point", 1.0)
        above = target + np.array([0.0, 0.0, 0.07])
        touch = target + np.array([0.0, 0.0, 0.002])
        pressed = target - np.array([0.0, 0.0, depth])
        wps = (
            Waypoint(
                pose(R, above),
                point,
                travel_time(start.T_world_frame[:3, 3], above, style.speed, 1.3),
                "approach",
                frame="tip",
            ),
            Waypoint(
                pose(R, touch),
                point,
                travel_time(above, touch, style.slow_speed, 0.8),
                "reach_press",
                frame="tip",
            ),
            Waypoint(
                pose(R, pressed), point, 0.8, "press", frame="tip", hold=0.4, joints={joint: pressed_value}
            ),
            Waypoint(
                pose(R, above),
                point,
                0.9,
                "release",
                frame="tip",
                joints={} if released_value is None else {joint: released_value},
            ),
            Waypoint(
                pose(R, above + np.array([-0.06, 0.0, 0.05])), OPEN, 1.0, "retreat", frame="tip", hold=0.3
            ),
        )
        return Plan(start, wps)

    return plan


PRESS_RUBRIC_STAPLER = (
    Stage("reach_press", 2, "show reach-press"),
    Stage("contact", 2, "success contact"),
    Stage("contact_position", 2, "good contact position"),
    Stage("press_down", 2, "press down"),
)
PRESS_RUBRIC_MOUSE = PRESS_RUBRIC_STAPLER


def _press_stages(
    prop: str,
    press_local: Sequence[float],
    joint: str,
    pressed: Callable[[float], bool],
    position_tol: float,
) -> Callable[[Task, Arrangement, Trace], dict[str, bool]]:
    def stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
        if len(trace) == 0:
            return {}
        place = arr.placements[prop]
        target = _world_point(place, press_local)
        tip = trace.tip()
        touch = trace.touch_mask(prop)
        near = np.linalg.norm(tip - target, axis=1) <= position_tol
        values = trace.joint(joint)
        return {
            "reach_press": min(min_distance(tip, target), min_distance(trace.grasp(), target))
            <= REACH_DISTANCE,
            "contact": bool(np.any(touch)),
            "contact_position": bool(np.any(touch & near)),
            "press_down": bool(np.any(np.array([pressed(v) for v in values]) & touch)),
        }

    return stages


STAPLER_OPEN = 0.28  # rest angle of the stapler arm under its spring (rad)
# Fingertip target on the open arm's top, near its free end (stapler frame): the arm's top surface
# there is at z = 0.072 when open and 0.044 when pressed shut; the fingertip's pad is ~6 mm thick.
STAPLER_PRESS_POINT = (-0.045, 0.0, 0.077)


def _success_when(
    stages: Callable[[Task, Arrangement, Trace], dict[str, bool]], stage: str
) -> Callable[[Task, Arrangement, Trace], bool]:
    """A success predicate: the named stage is achieved."""

    def success(task: Task, arr: Arrangement, trace: Trace) -> bool:
        return stages(task, arr, trace).get(stage, False)

    return success


def _stapler_pressed(angle: float) -> bool:
    return angle <= 0.08


def _mouse_pressed(travel: float) -> bool:
    return travel <= -0.003


MOUSE_PRESS_POINT = (0.025, 0.0, 0.033)  # the mouse's left button (mouse frame)
_STAPLER_STAGES = _press_stages("stapler", STAPLER_PRESS_POINT, "stapler_hinge", _stapler_pressed, 0.035)
_MOUSE_STAGES = _press_stages("mouse", MOUSE_PRESS_POINT, "mouse_press", _mouse_pressed, 0.025)


LAPTOP_RUBRIC = (
    Stage("reach_press", 2, "show reach-press"),
    Stage("lt30", 2, "press finish < 30 degrees"),
    Stage("lt15", 2, "press finish < 15 degrees"),
    Stage("closed", 2, "press finish = 0 degrees"),
)


def laptop_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Reach over the open lid's top edge, pull/push it down towards the keyboard, let go."""
    place = arr.placements["laptop"]
    start = _start_waypoint(style, rng)
    hinge = _world_point(place, (0.11, 0.0, 0.016))
    forward = place.matrix()[:3, 0]  # laptop +x: from the user towards the hinge
    lid_len = 0.22
    yaw = math.atan2(forward[1], forward[0]) + style.yaw_bias * 0.5
    R_flat = grasp_rotation(yaw, 0.25)
    angles = (P.LAPTOP_OPEN_ANGLE, 1.2, 0.6, 0.0)
    wps: list[Waypoint] = []
    prev = start.T_world_frame[:3, 3]
    for k, angle in enumerate(angles):
        # the lid's free edge (where the palm pushes) at this lid angle, slightly above it
        edge = hinge + lid_len * (-math.cos(angle) * forward + math.sin(angle) * np.array([0.0, 0.0, 1.0]))
        p = edge + np.array([0.0, 0.0, 0.03]) - 0.02 * forward
        if k == 0:
            p = p - 0.05 * forward + np.array([0.0, 0.0, 0.01])
            wps.append(
                Waypoint(
                    pose(R_flat, p), HandPose("flat", 0.3), travel_time(prev, p, style.speed, 1.4), "approach"
                )
            )
        else:
            wps.append(
                Waypoint(
                    pose(R_flat, p), HandPose("flat", 0.3), 0.8, f"close{k}", joints={"laptop_hinge": angle}
                )
            )
        prev = p
    up = prev + np.array([0.0, 0.0, 0.08])
    wps.append(Waypoint(pose(R_flat, up), OPEN, 0.9, "retreat", hold=0.3))
    return Plan(start, tuple(wps))


def laptop_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    place = arr.placements["laptop"]
    hinge = _world_point(place, (0.11, 0.0, 0.016))
    forward = place.matrix()[:3, 0]
    edge0 = hinge + 0.22 * (
        -math.cos(P.LAPTOP_OPEN_ANGLE) * forward + math.sin(P.LAPTOP_OPEN_ANGLE) * np.array([0, 0, 1.0])
    )
    final = math.degrees(trace.joint("laptop_hinge")[-1])
    return {
        "reach_press": min(min_distance(trace.grasp(), edge0), min_distance(trace.tip(), edge0)) <= 0.1,
        "lt30": final < 30.0,
        "lt15": final < 15.0,
        "closed": final <= 2.0,
    }


def laptop_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return len(trace) > 0 and math.degrees(trace.joint("laptop_hinge")[-1]) <= 2.0


DICE_RUBRIC = (
    Stage("reach_press", 1, "show reach-press"),
    Stage("contact", 1, "successful contact"),
    Stage("show_press", 2, "show press"),
    Stage("press_5cm", 2, "press > 5 cm"),
    Stage("rotate", 2, "successful press to make it rotate"),
)


def _dice_roll_pose(place: Placement, half: float, angle: float) -> FloatArray:
    """Dice pose after rolling ``angle`` about its far bottom edge (away from the user, +x of the
    table)."""
    T0 = place.matrix()
    pivot = np.array([place.x + half, place.y, 0.0])
    R = Rotation.from_euler("y", angle).as_matrix()
    T = np.eye(4)
    T[:3, :3] = R @ T0[:3, :3]
    T[:3, 3] = pivot + R @ (T0[:3, 3] - pivot)
    return T


def dice_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Press down on the near top edge of the die and push it forward so it rolls over."""
    place = arr.placements["dice"]
    half = 0.03
    start = _start_waypoint(style, rng)
    R = grasp_rotation(style.yaw_bias, style.press_pitch + rng.normal(0.0, 0.03))
    point = HandPose("point", 1.0)
    edge = np.array([place.x - half * 0.6, place.y, 2 * half])
    above = edge + np.array([-0.02, 0.0, 0.07])
    touch = edge + np.array([0.0, 0.0, 0.001])
    # the fingertip follows the rolling die's top-near edge: pivot at the far bottom edge
    wps: list[Waypoint] = [
        Waypoint(
            pose(R, above),
            point,
            travel_time(start.T_world_frame[:3, 3], above, style.speed, 1.3),
            "approach",
            frame="tip",
        ),
        Waypoint(
            pose(R, touch),
            point,
            travel_time(above, touch, style.slow_speed, 0.8),
            "reach_press",
            frame="tip",
        ),
    ]
    pivot = np.array([place.x + half, place.y, 0.0])
    for k, angle in enumerate((0.35, 0.8, math.pi / 2)):
        Ry = Rotation.from_euler("y", angle).as_matrix()
        p = pivot + Ry @ (touch - pivot)
        wps.append(
            Waypoint(
                pose(R, p),
                point,
                0.6,
                f"press{k}",
                frame="tip",
                prop_poses={"dice": _dice_roll_pose(place, half, angle)},
            )
        )
    last = wps[-1].T_world_frame[:3, 3]
    wps.append(
        Waypoint(pose(R, last + np.array([-0.04, 0.0, 0.08])), OPEN, 1.0, "retreat", frame="tip", hold=0.3)
    )
    return Plan(start, tuple(wps))


def dice_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    place = arr.placements["dice"]
    centre = np.array([place.x, place.y, 0.03])
    tip = trace.tip()
    touch = trace.touch_mask("dice")
    moved = 0.0
    if np.any(touch):
        idx = np.flatnonzero(touch)
        seg = tip[idx[0] : idx[-1] + 1]
        moved = float(np.sum(np.linalg.norm(np.diff(seg, axis=0), axis=1)))
        down = float(seg[0, 2] - seg[:, 2].min())
    else:
        down = 0.0
    rotation = float(tilt(trace, "dice")[-1])
    return {
        "reach_press": min_distance(tip, centre) <= REACH_DISTANCE,
        "contact": bool(np.any(touch)),
        "show_press": down >= 0.01,
        "press_5cm": moved >= 0.05,
        "rotate": rotation >= math.radians(60.0),
    }


def dice_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return len(trace) > 0 and float(tilt(trace, "dice")[-1]) >= math.radians(60.0)


# ----------------------------------------------------------------------------------------------
# Pushing (robot): cube / dice to the bulky bottle, flip the bottle down
# ----------------------------------------------------------------------------------------------
PUSH_RUBRIC = (
    Stage("reach_push", 2, "show reach-push"),
    Stage("contact", 2, "successful contact (object moves)"),
    Stage("show_push", 2, "show pushing towards the goal"),
    Stage("push", 2, "successful push"),
)
PUSH_GOAL_GAP = 0.035  # surface gap (m) to the bottle that counts as "at the bottle"


@dataclass(frozen=True)
class PushSpec:
    obj: P.Prop
    goal: P.Prop
    half: float  # object half width


_PUSH_SPECS: dict[str, PushSpec] = {}


def push_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    spec = _PUSH_SPECS[task.name]
    # object nearer the user, the bottle further away along a slightly oblique line
    x = rng.uniform(0.40, 0.46)
    y = rng.uniform(-0.12, 0.12)
    dist = rng.uniform(0.14, 0.18)
    heading = rng.uniform(-0.25, 0.25)
    gx, gy = x + dist * math.cos(heading), y + dist * math.sin(heading)
    return Arrangement(
        {
            spec.obj.name: Placement(x, y, heading + rng.uniform(-0.1, 0.1)),
            spec.goal.name: Placement(gx, gy, 0.0),
        },
        {"heading": heading},
    )


def push_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Put the flat hand behind the object and push it along the line to the bottle."""
    spec = _PUSH_SPECS[task.name]
    op, gp = arr.placements[spec.obj.name], arr.placements[spec.goal.name]
    start = _start_waypoint(style, rng)
    d = np.array([gp.x - op.x, gp.y - op.y])
    dist = float(np.linalg.norm(d))
    u = d / dist
    yaw = math.atan2(u[1], u[0])
    # fingers pointing down in front of the object's near face, pushing with the finger pads
    R = grasp_rotation(yaw, 1.35)
    h = 0.016
    behind = np.array([op.x, op.y]) - u * (spec.half + 0.045)
    touch = np.array([op.x, op.y]) - u * (spec.half + 0.012)
    # push until the object's face is about 1.5 cm from the bottle (the goal counts within 3.5 cm)
    travel = dist - spec.goal.inner_radius - spec.half - 0.01
    end = touch + u * travel
    hand = HandPose("flat", 0.2)
    wps = (
        Waypoint(
            pose(R, [*behind, h + 0.08]),
            hand,
            travel_time(start.T_world_frame[:3, 3], [*behind, h + 0.08], style.speed, 1.3),
            "approach",
            frame="tip",
        ),
        Waypoint(pose(R, [*behind, h]), hand, 0.9, "lower", frame="tip"),
        Waypoint(pose(R, [*touch, h]), hand, 0.6, "reach_push", frame="tip"),
        Waypoint(pose(R, [*end, h]), hand, max(1.5, travel / 0.06), "push", frame="tip", hold=0.2),
        Waypoint(pose(R, [*(end - u * 0.06), h + 0.1]), OPEN, 1.0, "retreat", frame="tip", hold=0.3),
    )
    return Plan(start, wps)


def _push_gap(spec: PushSpec, arr: Arrangement, pos: FloatArray) -> FloatArray:
    gp = arr.placements[spec.goal.name]
    return horizontal_distance(pos, (gp.x, gp.y)) - spec.goal.inner_radius - spec.half


def push_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    spec = _PUSH_SPECS[task.name]
    op = arr.placements[spec.obj.name]
    pos = trace.pos(spec.obj.name)
    gap = _push_gap(spec, arr, pos)
    moved = horizontal_distance(pos, (op.x, op.y))
    hand = np.concatenate([trace.tip(), trace.grasp()])
    return {
        "reach_push": min_distance(hand, np.array([op.x, op.y, spec.half])) <= REACH_DISTANCE,
        "contact": bool(np.any(moved >= 0.01)),
        "show_push": bool(gap.min() <= 0.5 * gap[0]),
        "push": bool(gap[-1] <= PUSH_GOAL_GAP),
    }


def push_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    spec = _PUSH_SPECS[task.name]
    return len(trace) > 0 and bool(_push_gap(spec, arr, trace.pos(spec.obj.name))[-1] <= PUSH_GOAL_GAP)


def push_task(name: str, title: str, prompt: str, spec: PushSpec) -> Task:
    _PUSH_SPECS[name] = spec
    return register(
        Task(
            name=name,
            title=title,
            prompt=prompt,
            embodiment="robot",
            skill="push",
            props=(spec.obj, spec.goal),
            rubric=PUSH_RUBRIC,
            arrange=push_arrange,
            plan=push_plan,
            stages=push_stages,
            success=push_success,
            roles={"object": spec.obj.name, "goal": spec.goal.name},
        )
    )


FLIP_RUBRIC = (
    Stage("reach_push", 2, "show reach-push"),
    Stage("contact", 2, "successful contact"),
    Stage("tilt", 2, "bottle tilts over 30 degrees"),
    Stage("down", 2, "bottle lies down"),
)


def flip_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    return Arrangement(sample_slots(rng, [Slot("black_bottle", 0.06, (0.42, 0.55), (-0.12, 0.12))]))


def flip_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Push the bottle's upper part away from the user with the finger pads until it falls."""
    bp = arr.placements["black_bottle"]
    start = _start_waypoint(style, rng)
    yaw = rng.normal(0.0, 0.1)
    u = np.array([math.cos(yaw), math.sin(yaw)])
    R = grasp_rotation(yaw, 1.35)
    h = 0.15
    behind = np.array([bp.x, bp.y]) - u * 0.09
    touch = np.array([bp.x, bp.y]) - u * 0.045
    end = np.array([bp.x, bp.y]) + u * 0.1
    hand = HandPose("flat", 0.2)
    wps = (
        Waypoint(
            pose(R, [*behind, h]),
            hand,
            travel_time(start.T_world_frame[:3, 3], [*behind, h], style.speed, 1.3),
            "approach",
            frame="tip",
        ),
        Waypoint(pose(R, [*touch, h]), hand, 0.8, "reach_push", frame="tip"),
        Waypoint(pose(R, [*end, h - 0.07]), hand, 1.6, "push", frame="tip", hold=0.6),
        Waypoint(pose(R, [*(end - u * 0.1), h + 0.05]), OPEN, 1.0, "retreat", frame="tip", hold=0.5),
    )
    return Plan(start, wps)


def flip_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    bp = arr.placements["black_bottle"]
    angle = tilt(trace, "black_bottle")
    hand = np.concatenate([trace.tip(), trace.grasp()])
    return {
        "reach_push": min_distance(hand, np.array([bp.x, bp.y, 0.12])) <= REACH_DISTANCE,
        "contact": bool(np.any(trace.touch_mask("black_bottle"))),
        "tilt": bool(np.any(angle >= math.radians(30.0))),
        "down": bool(angle[-1] >= math.radians(70.0)),
    }


def flip_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return len(trace) > 0 and bool(tilt(trace, "black_bottle")[-1] >= math.radians(70.0))


# ----------------------------------------------------------------------------------------------
# Unplug the charger (human)
# ----------------------------------------------------------------------------------------------
UNPLUG_RUBRIC = (
    Stage("reach_grasp", 2, "show reach-grasp"),
    Stage("grasp", 1, "successful grasp"),
    Stage("show_lift", 1, "show lifting"),
    Stage("unplug", 2, "successful unplug"),
    Stage("holding", 2, "still holding after unplugging"),
)
CHARGER_PLUGGED_Z = 0.024  # charger bottom in its socket (strip top)


def unplug_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    strip = sample_slots(rng, [Slot("power_strip", 0.12, (0.45, 0.58), (-0.1, 0.12), (-0.4, 0.4))])[
        "power_strip"
    ]
    socket = _world_point(strip, (0.055, 0.0, 0.0))
    return Arrangement(
        {"power_strip": strip, "charger": Placement(socket[0], socket[1], strip.yaw, CHARGER_PLUGGED_Z)}
    )


def unplug_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    cp = arr.placements["charger"]
    start = _start_waypoint(style, rng)
    charger = task.prop("charger")
    R = grasp_rotation(grasp_yaw(cp.yaw, False, rng, style), style.grasp_pitch)
    g = np.array([cp.x, cp.y, CHARGER_PLUGGED_Z + charger.grasp_z])
    pre = g + np.array([0.0, 0.0, 0.08])
    up = g + np.array([-0.03, 0.0, 0.12])
    hold = HandPose("grasp", 0.55)
    wps = (
        Waypoint(
            pose(R, pre),
            HandPose("open", 0.8),
            travel_time(start.T_world_frame[:3, 3], pre, style.speed, 1.2),
            "approach",
        ),
        Waypoint(pose(R, g), HandPose("open", 1.0), 0.9, "pregrasp"),
        Waypoint(pose(R, g), hold, 1.0, "grasp", hold=0.3, event="attach", prop="charger"),
        Waypoint(pose(R, g + np.array([0.0, 0.0, 0.03])), hold, 0.8, "unplug"),
        Waypoint(pose(R, up), hold, 1.0, "lift", hold=0.8),
    )
    return Plan(start, wps)


def unplug_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    cp = arr.placements["charger"]
    charger = task.prop("charger")
    held = trace.held_mask("charger")
    z = trace.pos("charger")[:, 2]
    unplugged = held & (z >= CHARGER_PLUGGED_Z + 0.03)
    return {
        "reach_grasp": min_distance(
            trace.grasp(), np.array([cp.x, cp.y, CHARGER_PLUGGED_Z + charger.grasp_z])
        )
        <= REACH_DISTANCE,
        "grasp": bool(np.any(held)),
        "show_lift": bool(np.any(held & (z >= CHARGER_PLUGGED_Z + 0.01))),
        "unplug": bool(np.any(unplugged)),
        "holding": bool(np.any(unplugged) and held[-1]),
    }


def unplug_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return unplug_stages(task, arr, trace).get("holding", False)


# ----------------------------------------------------------------------------------------------
# Pouring (human)
# ----------------------------------------------------------------------------------------------
POUR_RUBRIC = (
    Stage("reach_grasp", 1, "show reach-grasp"),
    Stage("grasp", 1, "successful grasp"),
    Stage("show_rotation", 2, "show rotation"),
    Stage("pour", 2, "successful pouring"),
    Stage("pour_position", 2, "good pour position"),
)
POUR_ANGLE = math.radians(80.0)


def pour_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    obj_y, tgt_y = _sides(rng)
    if obj_y[0] > 0:  # pour from right to left only: a right hand tips the bottle leftwards
        obj_y, tgt_y = tgt_y, obj_y
    return Arrangement(
        sample_slots(
            rng,
            [
                Slot("pink_bowl", 0.11, WORK_X, tgt_y, (-math.pi, math.pi)),
                Slot("bottle", 0.055, WORK_X, obj_y, (-math.pi, math.pi)),
            ],
            gap=0.06,
        )
    )


def _mouth(T: FloatArray) -> FloatArray:
    return (T @ np.array([0.0, 0.0, 0.19, 1.0]))[:3]


def pour_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    bp, tp = arr.placements["bottle"], arr.placements["pink_bowl"]
    bottle, bowl = task.prop("bottle"), task.prop("pink_bowl")
    start = _start_waypoint(style, rng)
    # side grasp: palm facing the bottle from the user's side, fingers pointing left-forward
    R = grasp_rotation(style.yaw_bias + 0.3, 0.1, roll=math.pi / 2)
    g = np.array([bp.x, bp.y, bottle.grasp_z])
    pre = g - 0.08 * R[:, 2] + np.array([0.0, 0.0, 0.03])  # back off along the palm normal
    hold = HandPose("grasp", 0.6)
    lift = g + np.array([0.0, 0.0, 0.1])
    # above the bowl: the mouth ends over the bowl centre after tipping about the hand's x axis
    over = np.array([tp.x, tp.y - 0.105, bowl.rim_z + 0.1])
    # tip the bottle's top towards +y (the bowl): a negative turn about the world x axis
    R_pour = Rotation.from_euler("x", -(POUR_ANGLE + 0.15)).as_matrix() @ R
    wps = (
        Waypoint(
            pose(R, pre),
            HandPose("open", 0.8),
            travel_time(start.T_world_frame[:3, 3], pre, style.speed, 1.2),
            "approach",
        ),
        Waypoint(pose(R, g), HandPose("open", 1.0), 0.9, "pregrasp"),
        Waypoint(pose(R, g), hold, 1.0, "grasp", hold=0.3, event="attach", prop="bottle"),
        Waypoint(pose(R, lift), hold, 0.9, "lift"),
        Waypoint(pose(R, over), hold, travel_time(lift, over, style.speed, 1.2), "transport"),
        Waypoint(pose(R_pour, over), hold, 1.3, "pour", hold=0.8),
        Waypoint(pose(R, over), hold, 1.0, "unpour"),
    )
    return Plan(start, wps)


def pour_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    bp, tp = arr.placements["bottle"], arr.placements["pink_bowl"]
    bowl = task.prop("pink_bowl")
    held = trace.held_mask("bottle")
    angle = tilt(trace, "bottle")
    mouths = np.array([_mouth(T) for T in trace.poses["bottle"]])
    over = horizontal_distance(mouths, (tp.x, tp.y))
    pouring = held & (angle >= POUR_ANGLE)
    return {
        "reach_grasp": min_distance(trace.grasp(), np.array([bp.x, bp.y, 0.08])) <= REACH_DISTANCE,
        "grasp": lifted_while_held(trace, "bottle", 0.0, 0.02),
        "show_rotation": bool(np.any(held & (angle >= math.radians(30.0)))),
        "pour": bool(np.any(pouring & (over <= bowl.inner_radius))),
        "pour_position": bool(
            np.any(pouring & (over <= 0.5 * bowl.inner_radius) & (mouths[:, 2] <= bowl.rim_z + 0.15))
        ),
    }


def pour_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return pour_stages(task, arr, trace).get("pour", False)


# ----------------------------------------------------------------------------------------------
# The registry
# ----------------------------------------------------------------------------------------------
GREEN = (0.15, 0.6, 0.25, 1.0)
PURPLE = (0.52, 0.28, 0.68, 1.0)
PINK = (0.95, 0.55, 0.7, 1.0)
WHITE = (0.95, 0.95, 0.95, 1.0)
RED = (0.82, 0.12, 0.12, 1.0)
BLACK = (0.08, 0.08, 0.09, 1.0)
ACROSS = (math.pi / 2 - 0.45, math.pi / 2 + 0.45)  # long axis across the view (graspable across it)

# --- human tasks (paper Table "All 15 human tasks") -------------------------------------------
pick_place_task(
    "bread_bucket",
    "Bread-Bucket",
    "drop bread to the green bucket.",
    "human",
    PickPlaceSpec(P.bread(), P.bucket("green_bucket", GREEN, height=0.153), "drop", object_yaw=ACROSS),
    "bucket",
)
pick_place_task(
    "orange_bucket",
    "Orange-Bucket",
    "put orange to the green bucket.",
    "human",
    PickPlaceSpec(P.orange(), P.bucket("green_bucket", GREEN, height=0.153), "drop", symmetric=True),
    "plate",
)
pick_place_task(
    "banana_plate",
    "Banana-Plate",
    "put banana to the white plate.",
    "human",
    PickPlaceSpec(P.banana(), P.plate("white_plate", WHITE), "place", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "toy_bear_box",
    "Toy Bear-Box",
    "put toy bear to the black box.",
    "human",
    PickPlaceSpec(
        P.toy_bear(),
        P.open_box("black_box", BLACK),
        "drop",
        symmetric=True,
        object_yaw=(-math.pi / 2 - 0.5, -math.pi / 2 + 0.5),
    ),
    "box",
)
pick_place_task(
    "mango_bowl_bypass",
    "Mango-Bowl (Bypass)",
    "put mango to pink bowl while avoiding obstacle by bypassing.",
    "human",
    PickPlaceSpec(
        P.mango(),
        P.bowl("pink_bowl", PINK),
        "drop",
        obstacle=P.bulky_bottle("obstacle", (0.3, 0.55, 0.8, 1.0), height=0.22),
        obstacle_mode="bypass",
        object_yaw=ACROSS,
    ),
    "bypass",
)
pick_place_task(
    "mango_bowl_lift",
    "Mango-Bowl (Lift)",
    "put mango to the pink bowl while avoiding obstacle by lifting.",
    "human",
    PickPlaceSpec(
        P.mango(),
        P.bowl("pink_bowl", PINK),
        "drop",
        obstacle=P.platform("obstacle", (0.85, 0.75, 0.3, 1.0), half_size=0.045, height=0.09),
        obstacle_mode="lift",
        object_yaw=ACROSS,
    ),
    "lift",
)
register(
    Task(
        name="press_stapler",
        title="Press Stapler",
        prompt="press the stapler.",
        embodiment="human",
        skill="press",
        props=(P.stapler(),),
        rubric=PRESS_RUBRIC_STAPLER,
        arrange=_single_prop_arrange("stapler", 0.1, WORK_X, (-0.12, 0.15), (-0.5, 0.5)),
        plan=_press_plan("stapler", STAPLER_PRESS_POINT, 0.03, "stapler_hinge", 0.02, STAPLER_OPEN),
        stages=_STAPLER_STAGES,
        success=_success_when(_STAPLER_STAGES, "press_down"),
        initial_joints={"stapler_hinge": STAPLER_OPEN},
    )
)
register(
    Task(
        name="close_laptop",
        title="Close Laptop",
        prompt="close silver laptop.",
        embodiment="human",
        skill="articulate",
        props=(P.laptop(),),
        rubric=LAPTOP_RUBRIC,
        arrange=_single_prop_arrange("laptop", 0.16, (0.48, 0.56), (-0.08, 0.1), (-0.3, 0.3)),
        plan=laptop_plan,
        stages=laptop_stages,
        success=laptop_success,
        initial_joints={"laptop_hinge": P.LAPTOP_OPEN_ANGLE},
    )
)
register(
    Task(
        name="press_dice",
        title="Press Dice",
        prompt="press red dice to make it rotation.",
        embodiment="human",
        skill="press",
        props=(P.dice(),),
        rubric=DICE_RUBRIC,
        arrange=_single_prop_arrange("dice", 0.07, WORK_X, (-0.15, 0.15), (-0.3, 0.3)),
        plan=dice_plan,
        stages=dice_stages,
        success=dice_success,
    )
)
register(
    Task(
        name="unplug_charger",
        title="Unplug Charger",
        prompt="unplug the white charger.",
        embodiment="human",
        skill="unplug",
        props=(P.power_strip(), P.charger()),
        rubric=UNPLUG_RUBRIC,
        arrange=unplug_arrange,
        plan=unplug_plan,
        stages=unplug_stages,
        success=unplug_success,
        roles={"object": "charger"},
    )
)
register(
    Task(
        name="pour_bottle",
        title="Pour Bottle",
        prompt="pour bottle to the pink bowl.",
        embodiment="human",
        skill="pour",
        props=(P.black_bottle("bottle", (0.35, 0.6, 0.85, 1.0)), P.bowl("pink_bowl", PINK)),
        rubric=POUR_RUBRIC,
        arrange=pour_arrange,
        plan=pour_plan,
        stages=pour_stages,
        success=pour_success,
        roles={"object": "bottle", "target": "pink_bowl"},
    )
)

# --- robot tasks (paper Table "All 15 robot tasks") --------------------------------------------
pick_place_task(
    "bread_pad",
    "Bread-Pad",
    "put bread to the red pad.",
    "robot",
    PickPlaceSpec(P.bread(), P.pad("red_pad", RED, height=0.003), "place", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "bread_platform",
    "Bread-Platform",
    "put bread to the high black platform.",
    "robot",
    PickPlaceSpec(
        P.bread(),
        P.platform("black_platform", BLACK, height=0.207),
        "place",
        object_yaw=ACROSS,
        target_side="left",
    ),
    "plate",
)
pick_place_task(
    "mango_bowl",
    "Mango-Bowl",
    "put mango to the pink bowl.",
    "robot",
    PickPlaceSpec(P.mango(), P.bowl("pink_bowl", PINK), "drop", object_yaw=ACROSS),
    "plate",
)
pick_place_task(
    "capybara_ppad",
    "Capybara-PPad",
    "put Capybara to the purple pad.",
    "robot",
    PickPlaceSpec(
        P.capybara(), P.pad("purple_pad", PURPLE, half_size=0.08, height=0.006), "place", object_yaw=ACROSS
    ),
    "plate",
)
pick_place_task(
    "chilli_plate",
    "Chilli-Plate",
    "put chilli to the white plate.",
    "robot",
    PickPlaceSpec(P.chilli(), P.plate("white_plate", WHITE), "place", object_yaw=ACROSS, grasp_amount=0.7),
    "plate",
)
pick_place_task(
    "cucumber_pbucket",
    "Cucumber-PBucket",
    "put cucumber to purple bucket.",
    "robot",
    PickPlaceSpec(
        P.cucumber(),
        P.bucket("purple_bucket", PURPLE, radius=0.095, height=0.12),
        "drop",
        object_yaw=(math.pi / 2 - 0.25, math.pi / 2 + 0.25),
        target_side="left",
    ),
    "plate",
)
pick_place_task(
    "panda_box",
    "Panda-Box",
    "put toy panda to the box.",
    "robot",
    PickPlaceSpec(
        P.toy_panda(),
        P.open_box("white_box", WHITE),
        "drop",
        symmetric=True,
        object_yaw=(-math.pi / 2 - 0.5, -math.pi / 2 + 0.5),
    ),
    "plate",
)
register(
    Task(
        name="press_mouse",
        title="Press Mouse",
        prompt="press the pink mouse.",
        embodiment="robot",
        skill="press",
        props=(P.mouse(),),
        rubric=PRESS_RUBRIC_MOUSE,
        arrange=_single_prop_arrange("mouse", 0.07, WORK_X, (-0.15, 0.15), (-0.4, 0.4)),
        plan=_press_plan("mouse", MOUSE_PRESS_POINT, 0.008, "mouse_press", -0.006, 0.0),
        stages=_MOUSE_STAGES,
        success=_success_when(_MOUSE_STAGES, "press_down"),
    )
)
push_task(
    "push_cube",
    "Push Cube",
    "push orange cube to the bulky bottle.",
    PushSpec(P.cube(), P.bulky_bottle("bulky_bottle", (0.3, 0.55, 0.8, 1.0)), 0.025),
)
push_task(
    "move_dice",
    "Move Dice",
    "move red dice to the bulky bottle.",
    PushSpec(P.dice(half=0.025), P.bulky_bottle("bulky_bottle", (0.3, 0.55, 0.8, 1.0)), 0.025),
)
register(
    Task(
        name="flip_down_bottle",
        title="Flip Down Bottle",
        prompt="flip down the black bottle.",
        embodiment="robot",
        skill="push",
        props=(P.black_bottle(),),
        rubric=FLIP_RUBRIC,
        arrange=flip_arrange,
        plan=flip_plan,
        stages=flip_stages,
        success=flip_success,
    )
)

MECHANISM_STUDY_TASKS: tuple[str, ...] = (
    "bread_bucket",
    "bread_pad",
    "bread_platform",
    "mango_bowl",
    "capybara_ppad",
    "banana_plate",
    "toy_bear_box",
)
