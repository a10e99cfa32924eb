"""Pick and place: put an object on a support or drop it into a container, optionally around or
over an obstacle."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import (
    REACH_DISTANCE,
    WORK_X,
    Arrangement,
    Plan,
    Style,
    Task,
    TaskEmbodiment,
    register,
)
from motiontrans.sim.tasks.common import (
    Slot,
    final_rest_on,
    grasp_yaw,
    horizontal_distance,
    lifted_while_held,
    min_distance,
    object_bottom,
    opposite_sides,
    sample_slots,
    start_waypoint,
    target_kind,
    xy_yaw,
)
from motiontrans.sim.world import Placement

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
    # How far above the grasp point the hand comes down from: over a tall object's top, so that the
    # fingers pointing down-forward do not sweep into it on the way there.
    approach_height: float = 0.09


_PICK_SPECS: dict[str, PickPlaceSpec] = {}
# Tasks that combine another skill with a pick-place register their pick-place part here.
PICK_SPECS = _PICK_SPECS


def _xy(placement: Placement) -> FloatArray:
    return np.array([placement.x, placement.y])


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
    obj_y, tgt_y = opposite_sides(rng)
    if (spec.target_side == "left" and tgt_y[0] < 0) or (spec.target_side == "right" and tgt_y[0] > 0):
        obj_y, tgt_y = tgt_y, obj_y
    slots = [
        Slot(spec.target.name, spec.target.radius, WORK_X, tgt_y),
        Slot(spec.obj.name, spec.obj.radius, WORK_X, obj_y, spec.object_yaw),
    ]
    return Arrangement(sample_slots(rng, slots))


def pick_place_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    spec = _PICK_SPECS[task.name]
    obj, target = spec.obj, spec.target
    op, tp = arr.placements[obj.name], arr.placements[target.name]
    start = start_waypoint(style, rng)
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
    kind = target_kind(target)
    dropping = spec.mode == "drop" or kind == "container"
    if dropping:
        place_z = target.rim_z + obj_bottom + 0.025 + rng.uniform(0.0, 0.015)
    else:
        place_z = target.support_z + obj_bottom + 0.008
    place_xy = np.array([tp.x, tp.y]) + rng.normal(0.0, 0.008, size=2)
    above_place = np.array([*place_xy, max(lift_z, place_z + 0.05)])
    place = np.array([*place_xy, place_z])
    pre = g + np.array([0.0, 0.0, spec.approach_height])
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
    near_target = target.inside(xy_yaw(tp), opos[:, :2], margin=0.06)
    out["reach_put"] = bool(np.any(held & near_target))
    out["put"] = final_rest_on(trace, obj, target, tp)
    release = trace.release_index(obj.name)
    if release is not None:
        bottom: float | FloatArray = object_bottom(obj, trace.poses[obj.name][release - 1])
        kind = target_kind(target)
        lo, hi = PUT_HEIGHT_RANGE[kind]
        reference = target.rim_z if kind == "container" else target.support_z
        over = bool(target.inside(xy_yaw(tp), opos[release - 1 : release, :2])[0])
        out["put_height"] = bool(over and lo <= bottom - reference <= hi)
    else:
        out["put_height"] = False
    out["put_position"] = out["put"] and bool(target.inside(xy_yaw(tp), opos[-1:, :2], scale=0.6)[0])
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
