"""Pushing (robot): cube / dice to the bulky bottle, flip the bottle down."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.robots.portable import norm
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, Arrangement, Plan, Style, Task, register
from motiontrans.sim.tasks.common import (
    Slot,
    horizontal_distance,
    min_distance,
    sample_slots,
    start_waypoint,
    tilt,
)
from motiontrans.sim.world import Placement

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
    start = start_waypoint(style, rng)
    d = np.array([gp.x - op.x, gp.y - op.y])
    dist = norm(d)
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
    start = start_waypoint(style, rng)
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
