"""What the task families share: arrangement sampling, plan pieces and trace predicates."""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

from motiontrans.geometry import FloatArray
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, Waypoint, grasp_rotation, pose
from motiontrans.sim.progress import Trace
from motiontrans.sim.tasks.base import WORK_Y, Arrangement, Plan, PlanFn, Style, Task
from motiontrans.sim.world import Placement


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


def opposite_sides(rng: np.random.Generator) -> tuple[tuple[float, float], tuple[float, float]]:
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


def per_embodiment(plans: Mapping[str, PlanFn]) -> PlanFn:
    """A demonstrator with one strategy per embodiment (keyed by ``Style.embodiment``): what a
    person's kinematic replay does is not always what works for the robot in physics. The scripted
    robot demos, the evaluation's ``scripted`` policy and its time limit all ask ``task.plan`` with
    the robot style, so this is where a task's robot strategy lives."""

    def plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
        return plans[style.embodiment](task, arr, rng, style)

    return plan


def start_waypoint(style: Style, rng: np.random.Generator) -> Waypoint:
    p = np.asarray(style.start) + rng.uniform(-0.02, 0.02, size=3)
    return Waypoint(pose(grasp_rotation(style.yaw_bias, style.grasp_pitch), p), OPEN, 0.0, "start")


def world_point(place: Placement, local: Sequence[float]) -> FloatArray:
    return (place.matrix() @ np.array([*local, 1.0]))[:3]


def single_prop_arrange(
    prop_name: str, radius: float, x: tuple[float, float], y: tuple[float, float], yaw: tuple[float, float]
) -> Callable[[Task, np.random.Generator], Arrangement]:
    def arrange(task: Task, rng: np.random.Generator) -> Arrangement:
        return Arrangement(sample_slots(rng, [Slot(prop_name, radius, x, y, yaw)]))

    return arrange


def success_when(
    stages: Callable[[Task, Arrangement, Trace], dict[str, bool]], stage: str
) -> Callable[[Task, Arrangement, Trace], bool]:
    """A success predicate: the named stage is achieved."""

    def success(task: Task, arr: Arrangement, trace: Trace) -> bool:
        return stages(task, arr, trace).get(stage, False)

    return success


def target_kind(target: P.Prop) -> str:
    return "container" if target.rim_z - target.support_z > 0.02 else "support"


def xy_yaw(place: Placement) -> tuple[float, float, float]:
    return (place.x, place.y, place.yaw)


# ----------------------------------------------------------------------------------------------
# Generic predicates
# ----------------------------------------------------------------------------------------------
def min_distance(points: FloatArray, target: FloatArray) -> float:
    return float(np.min(np.linalg.norm(points - target, axis=1))) if len(points) else math.inf


def lifted_while_held(trace: Trace, obj: str, rest_z: float, height: float) -> bool:
    held = trace.held_mask(obj)
    return bool(np.any(held & (trace.pos(obj)[:, 2] > rest_z + height)))


def horizontal_distance(points: FloatArray, centre: ArrayLike) -> FloatArray:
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
    top = target.rim_z + 0.01 if target_kind(target) == "container" else target.support_z + 0.05
    inside = bool(target.inside(xy_yaw(target_place), p[None, :2], radius_factor)[0])
    return inside and target.support_z - 0.02 <= p[2] <= top
