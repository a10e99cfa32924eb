"""Hinged box lids: opening the white cap-style box (robot) and opening it, then putting the toy
panda in (human).

The lid swings about the box's far top edge; the hand lifts the pull tab on the front edge from
below with the index finger and follows the tab's arc past vertical, where the lid falls onto its
stop. Rubrics read the lid's hinge angle from the trace.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, WORK_X, Arrangement, Plan, Style, Task
from motiontrans.sim.tasks.common import Slot, min_distance, opposite_sides, sample_slots, start_waypoint
from motiontrans.sim.tasks.pick_place import pick_place_plan, pick_place_stages
from motiontrans.sim.world import Placement

BOX = "white_box"
LID = f"{BOX}_lid"
OPENED = math.radians(60.0)  # "the box is open": the lid stands at least this far up
SWING = (0.35, 0.8, 1.25, 1.75)  # lid angles the finger carries the tab through (rad)
UNDER = 0.011  # the fingertip's centre this far below the tab's underside

OPEN_BOX_RUBRIC = (
    Stage("reach_lid", 2, "show reach-lid"),
    Stage("lift", 2, "lid lifted > 15 degrees"),
    Stage("open_half", 2, "lid opened > 45 degrees"),
    Stage("open", 2, "lid stays open > 60 degrees"),
)
# paper rubric "Open Box + Panda-Box"
OPEN_BOX_PANDA_RUBRIC = (
    Stage("open", 2, "open the white box"),
    Stage("continue", 1, "continue to move"),
    Stage("no_stop", 1, "no stop after open the box"),
    Stage("reach_grasp", 1, "reach the panda"),
    Stage("grasp", 1, "successful grasp the panda"),
    Stage("put", 2, "successful put"),
)


def _frame(task: Task, place: Placement) -> tuple[FloatArray, FloatArray, float]:
    """(hinge centre, box forward axis, tab radius about the hinge) in the world."""
    box = task.prop(BOX)
    T = place.matrix()
    hinge = (T @ np.array([*box.points["hinge"], 1.0]))[:3]
    tab = np.asarray(box.points["tab"])
    return hinge, T[:3, 0], float(np.hypot(*(tab - np.asarray(box.points["hinge"]))[[0, 2]]))


def tab_point(
    hinge: FloatArray, forward: FloatArray, radius: float, angle: float, below: float
) -> FloatArray:
    """Where the fingertip holds the tab up at lid ``angle``: on the tab's arc, ``below`` under it."""
    up = np.array([0.0, 0.0, 1.0])
    along = -math.cos(angle) * forward + math.sin(angle) * up
    normal = math.sin(angle) * forward + math.cos(angle) * up
    return hinge + radius * along - below * normal


def open_lid_waypoints(
    task: Task, arr: Arrangement, rng: np.random.Generator, style: Style, start: Waypoint
) -> list[Waypoint]:
    place = arr.placements[BOX]
    hinge, forward, radius = _frame(task, place)
    yaw = math.atan2(forward[1], forward[0]) + 0.5 * style.yaw_bias + rng.normal(0.0, 0.03)
    R = grasp_rotation(yaw, 0.15 + rng.normal(0.0, 0.02))  # finger almost level, pointing at the box
    point = HandPose("point", 1.0)
    under = tab_point(hinge, forward, radius - 0.004, 0.0, UNDER)
    front = under - 0.06 * forward + np.array([0.0, 0.0, 0.02])
    wps = [
        Waypoint(
            pose(R, front),
            point,
            travel_time(start.T_world_frame[:3, 3], front, style.speed, 1.3),
            "approach",
            frame="tip",
        ),
        Waypoint(
            pose(R, under), point, travel_time(front, under, style.slow_speed, 0.8), "reach_lid", frame="tip"
        ),
    ]
    for k, angle in enumerate(SWING):
        p = tab_point(hinge, forward, radius - 0.004, angle, UNDER)
        wps.append(Waypoint(pose(R, p), point, 0.7, f"lift{k}", frame="tip", joints={LID: angle}))
    last = wps[-1].T_world_frame[:3, 3]
    back = last - 0.06 * forward + np.array([0.0, 0.0, 0.02])
    # past vertical the lid falls back onto its stop
    wps.append(Waypoint(pose(R, back), OPEN, 0.8, "let_go", frame="tip", joints={LID: P.BOX_LID_RANGE[1]}))
    return wps


def open_box_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    start = start_waypoint(style, rng)
    wps = open_lid_waypoints(task, arr, rng, style, start)
    last = wps[-1].T_world_frame
    retreat = last[:3, 3] + np.array([-0.06, 0.0, 0.03])
    wps.append(Waypoint(pose(last[:3, :3], retreat), OPEN, 0.9, "retreat", frame="tip", hold=0.3))
    return Plan(start, tuple(wps))


def _tab_world(task: Task, arr: Arrangement) -> FloatArray:
    box = task.prop(BOX)
    return (arr.placements[BOX].matrix() @ np.array([*box.points["tab"], 1.0]))[:3]


def open_box_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    lid = trace.joint(LID)
    tab = _tab_world(task, arr)
    return {
        "reach_lid": min(min_distance(trace.tip(), tab), min_distance(trace.grasp(), tab)) <= REACH_DISTANCE,
        "lift": float(lid.max()) >= math.radians(15.0),
        "open_half": float(lid.max()) >= math.radians(45.0),
        "open": float(lid[-1]) >= OPENED,
    }


def open_box_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return len(trace) > 0 and float(trace.joint(LID)[-1]) >= OPENED


def arrange_box_alone(task: Task, rng: np.random.Generator) -> Arrangement:
    return Arrangement(sample_slots(rng, [Slot(BOX, 0.11, (0.46, 0.55), (-0.1, 0.1), (-0.3, 0.3))]))


def arrange_box_and_panda(task: Task, rng: np.random.Generator) -> Arrangement:
    obj_y, box_y = opposite_sides(rng)
    return Arrangement(
        sample_slots(
            rng,
            [
                Slot(BOX, 0.11, (0.46, 0.56), box_y, (-0.3, 0.3)),
                Slot("toy_panda", 0.06, WORK_X, obj_y, (-math.pi / 2 - 0.5, -math.pi / 2 + 0.5)),
            ],
        )
    )


def open_box_panda_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Open the lid, then the pick-place demonstrator puts the panda in, without a pause."""
    start = start_waypoint(style, rng)
    lid = open_lid_waypoints(task, arr, rng, style, start)
    put = pick_place_plan(task, arr, rng, style)
    first = put.waypoints[0]
    here = lid[-1].T_world_frame[:3, 3]
    moved = dataclasses.replace(
        first, duration=travel_time(here, first.T_world_frame[:3, 3], style.speed, 1.0)
    )
    return Plan(start, (*lid, moved, *put.waypoints[1:]))


def open_box_panda_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    lid = trace.joint(LID)
    opened = np.flatnonzero(lid >= OPENED)
    out = {
        k: v for k, v in pick_place_stages(task, arr, trace).items() if k in ("reach_grasp", "grasp", "put")
    }
    out["open"] = len(opened) > 0
    if not len(opened):
        return {**out, "continue": False, "no_stop": False}
    t = np.asarray(trace.t)
    g = trace.grasp()
    after = slice(int(opened[0]), len(trace))
    path = np.linalg.norm(np.diff(g[after], axis=0), axis=1)
    out["continue"] = float(path.sum()) >= 0.1
    # until the panda is grasped: the hand never rests (moves < 1 cm) for a whole second
    held = np.flatnonzero(trace.held_mask("toy_panda"))
    end = int(held[0]) if len(held) else len(trace)
    stop = False
    i0 = int(opened[0])
    for i in range(i0, end):
        j = int(np.searchsorted(t, t[i] + 1.0))
        if j >= end:
            break
        if float(np.linalg.norm(g[j] - g[i])) < 0.01:
            stop = True
            break
    out["no_stop"] = not stop
    return out
