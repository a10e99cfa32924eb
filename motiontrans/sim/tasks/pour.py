"""Pouring (human), and the robot's side-grasp pour that the liquid tasks share."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.sim.motion import HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, WORK_X, Arrangement, Plan, Style, Task
from motiontrans.sim.tasks.common import (
    Slot,
    horizontal_distance,
    lifted_while_held,
    min_distance,
    opposite_sides,
    per_embodiment,
    sample_slots,
    start_waypoint,
    tilt,
)
from motiontrans.sim.world import Placement

POUR_RUBRIC = (
    Stage("reach_grasp", 1, "show reach-grasp"),
    Stage("grasp", 1, "successful grasp"),
    Stage("show_rotation", 2, "show rotation"),
    Stage("pour", 2, "successful pouring"),
    Stage("pour_position", 2, "good pour position"),
)
POUR_ANGLE = math.radians(80.0)


def pour_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    obj_y, tgt_y = opposite_sides(rng)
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


def _pour_plan_person(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    bp, tp = arr.placements["bottle"], arr.placements["pink_bowl"]
    bottle, bowl = task.prop("bottle"), task.prop("pink_bowl")
    start = start_waypoint(style, rng)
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


# The robot's side grasp: fingers straight ahead (a heading of 0.3 rad to the left, the person's,
# leaves the Franka's wrist 1.9-2.9 cm short of the grasp on the right of the table, at its joint
# limits), palm against the vessel, index side up.
ROBOT_SIDE_YAW = 0.0
ROBOT_SIDE_PITCH = 0.1
# The hand comes down onto the grasp from this far above the vessel's top (its lowest finger is 4-5
# cm below the grasp point: nearer, the fingers swept the top on the way in) and stands this far off
# the vessel's side (the palm does not rub it on the way down; the closing fingers pull it in).
DESCEND_FROM = 0.07
# ... and from this far ahead along the fingers: straight above a vessel near the robot's base the
# elbow was at its limit, 1.3 cm short (the fingers and palm stay clear of the vessel coming back).
DESCEND_AHEAD = 0.04
PALM_CLEARANCE = 0.005
# On the first half of its way, the hand turns from palm-down to palm-sideways (the wrist's last
# joint turns by about 3.3 rad), rising a little: turned during a 1.2 s approach, the fast turn set
# the arm's first and third joints chattering against each other at their torque limits (the hand 5
# cm off its command for the next 3 s), and the turning hand's little finger swept low enough to hit
# a tall vessel near the start. Turned where it starts, near the robot's base, the elbow was at
# its limit.
TURN_S = 1.6
TURN_RISE = 0.03
PRE_TIP_S = 1.2


@dataclass(frozen=True)
class RobotPour:
    """A robot side-grasp pour: the vessel, where its mouth should end and how far to tip it
    (leftwards: the mouth ends left of where the vessel is held)."""

    vessel: str  # prop name
    place: Placement  # where the vessel stands
    grasp_z: float  # grasp height above the vessel's bottom
    mouth_z: float  # the mouth's height above the vessel's bottom
    width: float  # across the grasp
    aim: FloatArray  # world point the mouth ends at
    tip: float  # rad from upright, towards the aim
    amount: float = 0.62  # hand closure while holding
    pour_s: float = 1.3
    pour_hold: float = 0.8
    carry_above: float = 0.0  # the carry ends this far above the pour point (clears a tall target)
    carry_z: float = 0.0  # lowest lift height of the grasp point (clears a target on the way)
    carry_right_of: float = math.inf  # the upright vessel's carry ends right of this y (a tall target)
    pre_tip: float = 0.0  # > 0: tipped this far first, the mouth already at the aim
    droop: float = 0.0  # rad the vessel is expected to turn further in the hand while tipped


def robot_side_pour(
    pour: RobotPour, start: Waypoint, rng: np.random.Generator, style: Style
) -> list[Waypoint]:
    """Approach from above, grasp thumb last, lift, carry beside the target, tip, tip back.

    The hand comes straight down beside the vessel with the thumb back along the index (a thumb
    turned in sticks through the vessel's side: pushed in sideways it knocks a light vessel over),
    closes the fingers around it, then turns the thumb in. The tip turns the hand about the world x
    axis through the grasp point, carried to where that puts the mouth at the aim: the vessel's top
    swings leftwards and the hand rolls over it, as a right hand pours."""
    R = grasp_rotation(
        ROBOT_SIDE_YAW + rng.normal(0.0, 0.03), ROBOT_SIDE_PITCH + rng.normal(0.0, 0.02), roll=math.pi / 2
    )
    vp = pour.place
    g = np.array([vp.x, vp.y, pour.grasp_z]) - PALM_CLEARANCE * R[:, 2]
    above = np.array([g[0], g[1], pour.mouth_z + DESCEND_FROM]) + DESCEND_AHEAD * R[:, 0]
    # tipped leftwards only, about the world x axis (along the fingers): tipped towards a target
    # behind or in front of the vessel, the fingers pitched up and the wrist's last link hit the
    # table; tipped rightwards (the hand rolling under the vessel), the wrist's last joint ran into
    # its limit. A target on the right is poured into from further right.
    R_pour, over = _tipped(pour, R, g, pour.tip)
    carry = over + np.array([0.0, 0.0, pour.carry_above])
    carry[1] = min(carry[1], pour.carry_right_of - 0.5 * pour.width)
    lift = np.array([g[0], g[1], max(g[2] + 0.1, pour.carry_z)])
    back, hold = HandPose("open", 0.0), HandPose("grasp", pour.amount)
    wd = pour.width
    p0 = start.T_world_frame[:3, 3]
    turn = 0.5 * (p0 + above)
    turn[2] = max(p0[2], above[2]) + TURN_RISE
    wps = [
        Waypoint(pose(R, turn), back, TURN_S, "turn", width=wd),
        Waypoint(pose(R, above), back, travel_time(turn, above, style.speed, 1.2), "approach", width=wd),
        Waypoint(pose(R, g), back, travel_time(above, g, style.slow_speed, 0.9), "descend", width=wd),
        Waypoint(pose(R, g), HandPose("wrap", pour.amount), 0.7, "wrap", width=wd),
        Waypoint(pose(R, g), hold, 0.7, "grasp", hold=0.3, event="attach", prop=pour.vessel, width=wd),
        Waypoint(pose(R, lift), hold, 0.9, "lift", width=wd),
        Waypoint(pose(R, carry), hold, travel_time(lift, carry, style.speed, 1.2), "transport", width=wd),
        Waypoint(pose(R_pour, over), hold, pour.pour_s, "pour", hold=pour.pour_hold, width=wd),
        Waypoint(pose(R, carry), hold, 1.0, "unpour", width=wd),
    ]
    if pour.pre_tip > 0.0:  # first tip just short of spilling, then on over the aim
        R_pre, over_pre = _tipped(pour, R, g, pour.pre_tip)
        wps.insert(-2, Waypoint(pose(R_pre, over_pre), hold, PRE_TIP_S, "tip", width=wd))
    return wps


def _tipped(pour: RobotPour, R: FloatArray, g: FloatArray, tip: float) -> tuple[FloatArray, FloatArray]:
    """(hand rotation, grasp point) tipped by ``tip`` with the mouth at the aim. The vessel is
    expected to turn ``pour.droop`` further in the hand about its bottom (where the grasp weld
    holds it)."""
    R_tip = Rotation.from_euler("x", -tip).as_matrix() @ R
    bottom = np.array([pour.place.x, pour.place.y, 0.0])
    axis = Rotation.from_euler("x", -(tip + pour.droop)).as_matrix()[:, 2]
    return R_tip, pour.aim - R_tip @ (R.T @ (bottom - g)) - pour.mouth_z * axis


def _pour_plan_robot(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """The side-grasp pour of :func:`robot_side_pour`, the mouth tipped past the rubric's angle
    over the bowl's centre, low over its rim."""
    bp, tp = arr.placements["bottle"], arr.placements["pink_bowl"]
    bottle, bowl = task.prop("bottle"), task.prop("pink_bowl")
    start = start_waypoint(style, rng)
    pour = RobotPour(
        "bottle",
        bp,
        bottle.grasp_z,
        bottle.height,
        bottle.grasp_width,
        np.array([tp.x, tp.y, bowl.rim_z + 0.06]),
        POUR_ANGLE + 0.25,
    )
    return Plan(start, tuple(robot_side_pour(pour, start, rng, style)))


pour_plan = per_embodiment({"human": _pour_plan_person, "robot": _pour_plan_robot})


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
