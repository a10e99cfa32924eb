"""Cloth: wiping the towel to a target (human: to the bulky bottle; robot: left or right to the
pink bowl) and folding it (human).

The towel is MuJoCo's own flex (:func:`motiontrans.sim.props.cloth`); every rubric reads its
vertices from the trace (the ``"<towel>_<i>:<axis>"`` prop joints). In robot worlds the flat hand
presses the towel and friction drags it; the kinematic human executor moves the vertices the way
the plan says (slid with the hand, or the near half folded over the far half).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from motiontrans.geometry import FloatArray
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, Arrangement, Plan, Style, Task
from motiontrans.sim.tasks.common import Slot, opposite_sides, sample_slots, start_waypoint
from motiontrans.sim.world import Placement

TOWEL = "towel"
REST = P.cloth_rest()
HALF_LENGTH = float(REST[:, 0].max())  # along the towel's x (its long side)
PRESS_HEIGHT = 0.03  # the hand counts as pressing the towel below this height over it
PRESS_TIP_Z = 0.006  # fingertip target while wiping: 3 mm into the cloth lying on the table

# paper rubric "Wipe Towel"; the robot's "Towel R/L Bowl" gets the same
WIPE_RUBRIC = (
    Stage("reach_press", 2, "show reach-press"),
    Stage("press", 2, "successful press"),
    Stage("show_push", 2, "show pushing (including retry)"),
    Stage("push", 2, "successful pushing"),
)
FOLD_RUBRIC = (
    Stage("reach_grasp", 2, "show reach-grasp (the near edge)"),
    Stage("grasp", 2, "lift the near edge"),
    Stage("show_fold", 2, "carry the edge over the towel"),
    Stage("fold", 2, "near half lies on the far half"),
)


@dataclass(frozen=True)
class WipeSpec:
    target: P.Prop
    reach: float  # the towel's centre ends within this distance of the target's centre


WIPE_SPECS: dict[str, WipeSpec] = {}


@dataclass(frozen=True)
class WipeStroke:
    """How an embodiment wipes: the flat fingers' pitch below horizontal (rad), where the fingertips
    press (this far behind the towel's centre, along the push), how far past the planned shift the
    hand goes, and the push's pace (None: two strokes of 1.4 s)."""

    pitch: float
    behind: float
    overshoot: float = 0.0
    push_speed: float | None = None


# The robot's physics differs from the person's kinematic replay, so its stroke does too: with the
# fingers at 0.5 rad the thumb, below the palm, drags on the table and lifts the fingertips off the
# cloth; pressing near the centre and pushing slowly lets the cloth creep out from under the
# fingertips (hand-cloth friction 1.2 against cloth-table 1.0, soft contacts), so the robot presses
# the trailing half with steeper fingers, in one brisk push that ends a little past the shift.
WIPE_STROKES: dict[str, WipeStroke] = {
    "human": WipeStroke(0.5, 0.02),
    "robot": WipeStroke(0.8, 0.04, overshoot=0.04, push_speed=0.22),
}


def towel_joints(offsets: FloatArray) -> dict[str, float]:
    names = [f"{TOWEL}_{i}:{a}" for i in range(len(REST)) for a in P.VERTEX_AXES]
    return {n: float(v) for n, v in zip(names, np.asarray(offsets).ravel(), strict=True)}


def vertices(arr: Arrangement, trace: Trace) -> FloatArray:
    """(ticks, vertices, 3) world positions of the towel's vertices."""
    names = [f"{TOWEL}_{i}:{a}" for i in range(len(REST)) for a in P.VERTEX_AXES]
    local = np.stack([trace.joint(n) for n in names], axis=1).reshape(len(trace), -1, 3) + REST
    T = arr.placements[TOWEL].matrix()
    return local @ T[:3, :3].T + T[:3, 3]


def wipe_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    spec = WIPE_SPECS[task.name]
    towel_y, tgt_y = opposite_sides(rng)
    slots = [
        Slot(spec.target.name, spec.target.radius, (0.45, 0.58), tgt_y),
        Slot(TOWEL, 0.1, (0.45, 0.55), towel_y, (-0.25, 0.25)),
    ]
    return Arrangement(sample_slots(rng, slots, gap=0.06))


def _slide(place: Placement, shift: FloatArray) -> dict[str, float]:
    """Vertex offsets of the towel slid by a world shift (prop frame offsets)."""
    local = place.matrix()[:3, :3].T @ np.asarray(shift)
    return towel_joints(np.tile(local, (len(REST), 1)))


def wipe_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Flat hand down on the towel, push it along the table towards the target, lift off."""
    spec = WIPE_SPECS[task.name]
    tw, tp = arr.placements[TOWEL], arr.placements[spec.target.name]
    start = start_waypoint(style, rng)
    d = np.array([tp.x - tw.x, tp.y - tw.y, 0.0])
    dist = float(np.linalg.norm(d))
    u = d / dist
    stroke = WIPE_STROKES[style.embodiment]
    shift = u * max(dist - spec.reach * 0.3, 0.0)
    push = shift + stroke.overshoot * u  # where the hand goes (the towel's vertices: ``shift``)
    half_s = 1.4
    if stroke.push_speed is not None:
        half_s = travel_time(np.zeros(3), 0.5 * push, stroke.push_speed, 0.5)
    # the flat hand's fingertips press into the cloth (tip frame), tilted down
    R = grasp_rotation(style.yaw_bias * 0.5, stroke.pitch + rng.normal(0.0, 0.02))
    flat = HandPose("flat", 0.2)
    centre = np.array([tw.x, tw.y, 0.0]) - stroke.behind * u
    above = centre + np.array([0.0, 0.0, 0.08])
    press = centre + np.array([0.0, 0.0, PRESS_TIP_Z])
    wps = (
        Waypoint(
            pose(R, above),
            flat,
            travel_time(start.T_world_frame[:3, 3], above, style.speed, 1.3),
            "approach",
            frame="tip",
        ),
        Waypoint(
            pose(R, press),
            flat,
            travel_time(above, press, style.slow_speed, 0.8),
            "reach_press",
            frame="tip",
            hold=0.2,
        ),
        Waypoint(
            pose(R, press + 0.5 * push), flat, half_s, "push0", frame="tip", joints=_slide(tw, 0.5 * shift)
        ),
        Waypoint(
            pose(R, press + push), flat, half_s, "push1", frame="tip", joints=_slide(tw, shift), hold=0.2
        ),
        Waypoint(
            pose(R, press + push + np.array([-0.04, 0.0, 0.09])), OPEN, 1.0, "retreat", frame="tip", hold=0.3
        ),
    )
    return Plan(start, wps)


def wipe_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    spec = WIPE_SPECS[task.name]
    tp = arr.placements[spec.target.name]
    v = vertices(arr, trace)
    centre = v.mean(axis=1)
    g = trace.tip()
    over = np.linalg.norm(g[:, :2] - centre[:, :2], axis=1) <= HALF_LENGTH
    pressing = over & (g[:, 2] <= PRESS_HEIGHT)
    gap = np.linalg.norm(centre[:, :2] - np.array([tp.x, tp.y]), axis=1)
    return {
        "reach_press": min(
            float(np.min(np.linalg.norm(g - centre[0], axis=1))),
            float(np.min(np.linalg.norm(trace.grasp() - centre[0], axis=1))),
        )
        <= REACH_DISTANCE,
        "press": bool(np.any(pressing)),
        "show_push": float(gap[0] - gap.min()) >= 0.03,
        "push": float(gap[-1]) <= spec.reach,
    }


def wipe_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return wipe_stages(task, arr, trace).get("push", False)


def fold_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    return Arrangement(sample_slots(rng, [Slot(TOWEL, 0.1, (0.46, 0.54), (-0.1, 0.1), (-0.25, 0.25))]))


def _folded(angle: float) -> FloatArray:
    """Vertex offsets with the near half (x < 0) turned ``angle`` about the middle line x = 0."""
    out = np.zeros_like(REST)
    near = REST[:, 0] < -1e-9
    d = -REST[near, 0]
    lift = 2.0 * P.CLOTH_RADIUS * (angle / math.pi)  # ends one cloth thickness above the far half
    out[near, 0] = -d * math.cos(angle) + d
    out[near, 2] = d * math.sin(angle) + lift
    return out


def fold_plan(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Pinch the near edge's middle, lift it over the towel and lay it on the far edge."""
    tw = arr.placements[TOWEL]
    T = tw.matrix()
    start = start_waypoint(style, rng)
    yaw = math.atan2(T[1, 0], T[0, 0]) + 0.5 * style.yaw_bias
    R = grasp_rotation(yaw, style.grasp_pitch)
    pinch = HandPose("grasp", 0.8)

    def edge(angle: float) -> FloatArray:
        local = np.array([-HALF_LENGTH * math.cos(angle), 0.0, HALF_LENGTH * math.sin(angle) + 0.012])
        return (T @ np.array([*local, 1.0]))[:3]

    e0 = edge(0.0)
    above = e0 + np.array([0.0, 0.0, 0.07])
    wps = [
        Waypoint(
            pose(R, above),
            HandPose("open", 0.8),
            travel_time(start.T_world_frame[:3, 3], above, style.speed, 1.3),
            "approach",
        ),
        Waypoint(
            pose(R, e0), HandPose("open", 1.0), travel_time(above, e0, style.slow_speed, 0.8), "pregrasp"
        ),
        Waypoint(pose(R, e0), pinch, 0.8, "pinch", hold=0.2),
    ]
    for k, angle in enumerate((math.pi / 4, math.pi / 2, 3 * math.pi / 4, math.pi)):
        wps.append(
            Waypoint(pose(R, edge(angle)), pinch, 0.8, f"fold{k}", joints=towel_joints(_folded(angle)))
        )
    last = wps[-1].T_world_frame[:3, 3]
    wps.append(Waypoint(pose(R, last + np.array([0.0, 0.0, 0.02])), OPEN, 0.6, "release", hold=0.2))
    wps.append(Waypoint(pose(R, last + np.array([-0.05, 0.0, 0.08])), OPEN, 0.9, "retreat", hold=0.3))
    return Plan(start, tuple(wps))


def fold_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    v = vertices(arr, trace)
    near = REST[:, 0] < -1e-9
    far = REST[:, 0] > 1e-9
    edge = REST[:, 0] <= REST[:, 0].min() + 1e-9
    g = trace.grasp()
    closed = np.asarray(trace.closure) >= 0.3
    edge_mid = v[:, edge].mean(axis=1)
    near_edge = np.linalg.norm(g - edge_mid, axis=1) <= 0.04
    lifted = v[:, edge, 2].mean(axis=1) >= 0.03
    # the near half's vertices end on their mirror images in the far half
    mirror = REST[near] * np.array([-1.0, 1.0, 1.0])
    T = arr.placements[TOWEL].matrix()
    target = mirror @ T[:3, :3].T + T[:3, 3]
    err = np.linalg.norm(v[-1, near, :2] - target[:, :2], axis=1)
    edge_travel = float(np.max(np.linalg.norm(edge_mid[:, :2] - edge_mid[0, :2], axis=1)))
    return {
        "reach_grasp": float(np.min(np.linalg.norm(g - edge_mid[0], axis=1))) <= REACH_DISTANCE,
        "grasp": bool(np.any(closed & near_edge & lifted)),
        "show_fold": edge_travel >= HALF_LENGTH,
        "fold": bool(np.all(err <= 0.025)) and bool(np.all(v[-1, far, 2] < 0.02)),
    }


def fold_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return fold_stages(task, arr, trace).get("fold", False)
