"""Pressing (stapler, mouse, dice) and closing the laptop."""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray
from motiontrans.sim import props as P
from motiontrans.sim.motion import OPEN, HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, Arrangement, Plan, Style, Task
from motiontrans.sim.tasks.common import min_distance, per_embodiment, start_waypoint, tilt, world_point
from motiontrans.sim.world import Placement


def approach_and_touch(
    R: FloatArray, start: Waypoint, above: FloatArray, touch: FloatArray, point: HandPose, style: Style
) -> list[Waypoint]:
    """The fingertip's way to a press: over the spot at the style's speed, then down to touch it."""
    return [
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


def press_plan(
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
        start = start_waypoint(style, rng)
        target = world_point(place, press_local)
        R = grasp_rotation(style.yaw_bias + rng.normal(0.0, 0.05), style.press_pitch + rng.normal(0.0, 0.03))
        point = HandPose("point", 1.0)
        above = target + np.array([0.0, 0.0, 0.07])
        touch = target + np.array([0.0, 0.0, 0.002])
        pressed = target - np.array([0.0, 0.0, depth])
        wps = (
            *approach_and_touch(R, start, above, touch, point, style),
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


def press_stages(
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
        target = world_point(place, press_local)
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


_STAPLER_HINGE = (0.065, 0.0, 0.024)  # the arm's hinge (stapler frame; props.stapler)
_STAPLER_SHUT = 0.0  # the arm's lower joint limit: shut on the base
_STAPLER_PAD_PRESS = 0.004  # the fingertip pad's squeeze against the shut arm


def _stapler_tip_at(place: Placement, angle: float, squeeze: float = 0.0) -> FloatArray:
    """World point of the fingertip riding on the arm's press point with the arm at ``angle``: the
    press point is fixed to the arm and turns with it round the hinge (``squeeze``: pad compression,
    straight down)."""
    hinge = np.array(_STAPLER_HINGE)
    d = np.array(STAPLER_PRESS_POINT) - hinge
    turn = Rotation.from_euler("y", angle - STAPLER_OPEN).as_matrix()
    return world_point(place, hinge + turn @ d) - np.array([0.0, 0.0, squeeze])


def _stapler_plan_person(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Point with the index finger, touch the open arm's top near its free end and push it down
    until it shuts, the fingertip staying on the arm as it turns round its hinge (the pad squeezes
    a little at the bottom), then let it spring back and come up (the kinematic replay moves the
    arm as planned)."""
    place = arr.placements["stapler"]
    start = start_waypoint(style, rng)
    target = world_point(place, STAPLER_PRESS_POINT)
    R = grasp_rotation(style.yaw_bias + rng.normal(0.0, 0.05), style.press_pitch + rng.normal(0.0, 0.03))
    point = HandPose("point", 1.0)
    above = target + np.array([0.0, 0.0, 0.07])
    touch = target + np.array([0.0, 0.0, 0.002])
    half = 0.5 * (STAPLER_OPEN + _STAPLER_SHUT)
    wps = (
        *approach_and_touch(R, start, above, touch, point, style),
        Waypoint(
            pose(R, _stapler_tip_at(place, half)),
            point,
            0.4,
            "press0",
            frame="tip",
            joints={"stapler_hinge": half},
        ),
        Waypoint(
            pose(R, _stapler_tip_at(place, _STAPLER_SHUT, _STAPLER_PAD_PRESS)),
            point,
            0.4,
            "press",
            frame="tip",
            hold=0.4,
            joints={"stapler_hinge": _STAPLER_SHUT},
        ),
        Waypoint(pose(R, above), point, 0.9, "release", frame="tip", joints={"stapler_hinge": STAPLER_OPEN}),
        Waypoint(pose(R, above + np.array([-0.06, 0.0, 0.05])), OPEN, 1.0, "retreat", frame="tip", hold=0.3),
    )
    return Plan(start, wps)


# The robot's scripted press (SR 1.00 in physics) stays the straight-down one.
stapler_plan = per_embodiment(
    {
        "human": _stapler_plan_person,
        "robot": press_plan("stapler", STAPLER_PRESS_POINT, 0.03, "stapler_hinge", 0.02, STAPLER_OPEN),
    }
)


def _stapler_pressed(angle: float) -> bool:
    return angle <= 0.08


def _mouse_pressed(travel: float) -> bool:
    return travel <= -0.003


MOUSE_PRESS_POINT = (0.025, 0.0, 0.033)  # the mouse's left button (mouse frame)
STAPLER_STAGES = press_stages("stapler", STAPLER_PRESS_POINT, "stapler_hinge", _stapler_pressed, 0.035)
MOUSE_STAGES = press_stages("mouse", MOUSE_PRESS_POINT, "mouse_press", _mouse_pressed, 0.025)


LAPTOP_RUBRIC = (
    Stage("reach_press", 2, "show reach-press"),
    Stage("lt30", 2, "press finish < 30 degrees"),
    Stage("lt15", 2, "press finish < 15 degrees"),
    Stage("closed", 2, "press finish = 0 degrees"),
)


LID_LENGTH = 0.22  # hinge to the lid's free edge (props.laptop)
# The lid leans back past vertical (and creeps open towards its 1.9 rad stop before the hand gets
# there), and its hinge friction (0.25 N m) outweighs the lid's gravity torque (at most 0.23 N m):
# the robot must pull it over and then press it all the way down.
_HOOK_FROM_ANGLE = 1.8  # where the robot expects the lid's top edge when it hooks it (rad)
_HOOK_TO_ANGLE = 1.0  # where the hook lets go and the fingertips press on the lid's back
_HOOK_BELOW_EDGE = 0.015  # grasp centre this far below the lid's top edge, along the lid
_PRESS_RADIUS = 0.15  # the fingertips press the lid's back this far from the hinge
_PRESS_OFFSET = 0.018  # fingertip above the lid's outer surface (the lid's 4 mm half-thickness + pad)


def _lid_frame(place: Placement) -> tuple[FloatArray, FloatArray]:
    """(hinge point, laptop +x: from the user towards the hinge) in the world."""
    return world_point(place, (0.11, 0.0, 0.016)), place.matrix()[:3, 0]


def _lid_point(hinge: FloatArray, forward: FloatArray, angle: float, along: float, out: float) -> FloatArray:
    """The point ``along`` from the hinge on the lid at ``angle``, ``out`` off its outer face (the back
    of the open lid, its top once closed)."""
    up = np.array([0.0, 0.0, 1.0])
    direction = -math.cos(angle) * forward + math.sin(angle) * up
    normal = math.sin(angle) * forward + math.cos(angle) * up
    return hinge + along * direction + out * normal


def _laptop_plan_robot(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Hook the open lid's top edge from above with curled fingers and pull it over towards the
    user, then let go, put the fingertips on the lid's back and press it down flat."""
    hinge, forward = _lid_frame(arr.placements["laptop"])
    start = start_waypoint(style, rng)
    yaw = math.atan2(forward[1], forward[0])
    R_hook = grasp_rotation(yaw, 0.2 + rng.normal(0.0, 0.03))  # palm down, fingers over the lid
    open_hand, hook = HandPose("open", 0.3), HandPose("grasp", 0.55)
    edge = _lid_point(hinge, forward, _HOOK_FROM_ANGLE, LID_LENGTH - _HOOK_BELOW_EDGE, 0.0)
    over = edge + np.array([0.0, 0.0, 0.05])
    wps = [
        Waypoint(
            pose(R_hook, over),
            open_hand,
            travel_time(start.T_world_frame[:3, 3], over, style.speed, 1.4),
            "approach",
        ),
        Waypoint(pose(R_hook, edge), open_hand, travel_time(over, edge, style.slow_speed, 0.8), "reach_lid"),
        Waypoint(pose(R_hook, edge), hook, 0.6, "hook", hold=0.1),
    ]
    for k, angle in enumerate(np.linspace(_HOOK_FROM_ANGLE, _HOOK_TO_ANGLE, 4)[1:]):
        p = _lid_point(hinge, forward, float(angle), LID_LENGTH - _HOOK_BELOW_EDGE, 0.0)
        wps.append(Waypoint(pose(R_hook, p), hook, 0.7, f"pull{k}", joints={"laptop_hinge": float(angle)}))
    wps.append(Waypoint(wps[-1].T_world_frame, OPEN, 0.5, "let_go"))
    R_press = grasp_rotation(yaw, 0.6 + rng.normal(0.0, 0.03))
    # at the end the fingertips press 6 mm into the closed lid (the position servos hold it down)
    wps += _push_lid_shut(hinge, forward, R_press, _PRESS_OFFSET, 0.006, ("over_lid", "close"))
    return Plan(start, tuple(wps))


def _push_lid_shut(
    hinge: np.ndarray,
    forward: np.ndarray,
    R_press: np.ndarray,
    tip_out: float,
    squeeze: float,
    labels: tuple[str, str],
) -> list[Waypoint]:
    """From above the lid's back at the hook's end angle, the fingertips (``tip_out`` above the
    hinge plane) follow the lid down to shut, pressing ``squeeze`` into it at the end, then retreat.
    ``labels``: the first waypoint's and the push waypoints' prefix."""
    flat = HandPose("flat", 0.2)
    lifted = _lid_point(hinge, forward, _HOOK_TO_ANGLE, _PRESS_RADIUS, tip_out + 0.05)
    wps = [Waypoint(pose(R_press, lifted), flat, 0.9, labels[0], frame="tip")]
    for k, angle in enumerate(np.linspace(_HOOK_TO_ANGLE, 0.0, 4)):
        closed = k == 3
        out = tip_out - (squeeze if closed else 0.0)
        p = _lid_point(hinge, forward, float(angle), _PRESS_RADIUS, out)
        wps.append(
            Waypoint(
                pose(R_press, p),
                flat,
                0.7,
                f"{labels[1]}{k}",
                frame="tip",
                hold=0.3 if closed else 0.0,
                joints={"laptop_hinge": float(angle)},
            )
        )
    up = wps[-1].T_world_frame[:3, 3] + np.array([-0.03, 0.0, 0.08])
    wps.append(Waypoint(pose(R_press, up), OPEN, 0.9, "retreat", frame="tip", hold=0.3))
    return wps


# A person closes the lid the way the robot does, only where they see it: the lid stands at its
# opening angle in their (kinematic) world. Fingers over its top edge pull it towards them; past
# the upright they let go and push its back down with the fingertips until it shuts, their pads
# pressing a few millimetres into the closed lid.
_PERSON_HOOK_BELOW_EDGE = 0.015  # grasp centre this far below the lid's top edge, along the lid
_PERSON_HOOK_BEHIND = 0.004  # ... in the lid's mid-plane: the edge sits inside the curled fingers
_PERSON_TIP_OUT = 0.013  # index tip above the lid's hinge plane on its back: 8 mm lid + 5 mm pad
_PERSON_PAD_PRESS = 0.004  # the pads' squeeze against the shut lid


def _laptop_plan_person(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Hook the open lid's top edge from above with curled fingers and pull it towards oneself,
    let go, put the fingertips on the lid's back and push it down flat (the kinematic replay moves
    the lid as planned; the hand stays on the lid throughout, where a real hand touches it)."""
    hinge, forward = _lid_frame(arr.placements["laptop"])
    start = start_waypoint(style, rng)
    yaw = math.atan2(forward[1], forward[0]) + style.yaw_bias * 0.5
    R_hook = grasp_rotation(yaw, 0.2 + rng.normal(0.0, 0.03))  # palm down, fingers over the lid
    open_hand, hook = HandPose("open", 0.3), HandPose("grasp", 0.55)
    open_angle = P.LAPTOP_OPEN_ANGLE
    along = LID_LENGTH - _PERSON_HOOK_BELOW_EDGE
    edge = _lid_point(hinge, forward, open_angle, along, _PERSON_HOOK_BEHIND)
    over = edge + np.array([0.0, 0.0, 0.05])
    wps = [
        Waypoint(
            pose(R_hook, over),
            open_hand,
            travel_time(start.T_world_frame[:3, 3], over, style.speed, 1.4),
            "approach",
        ),
        Waypoint(pose(R_hook, edge), open_hand, travel_time(over, edge, style.slow_speed, 0.8), "reach_edge"),
        Waypoint(pose(R_hook, edge), hook, 0.6, "curl", hold=0.1),
    ]
    for k, angle in enumerate(np.linspace(open_angle, _HOOK_TO_ANGLE, 4)[1:]):
        p = _lid_point(hinge, forward, float(angle), along, _PERSON_HOOK_BEHIND)
        wps.append(Waypoint(pose(R_hook, p), hook, 0.7, f"draw{k}", joints={"laptop_hinge": float(angle)}))
    wps.append(Waypoint(wps[-1].T_world_frame, OPEN, 0.5, "release_edge"))
    R_press = grasp_rotation(yaw, 0.6 + rng.normal(0.0, 0.03))
    wps += _push_lid_shut(hinge, forward, R_press, _PERSON_TIP_OUT, _PERSON_PAD_PRESS, ("onto_back", "push"))
    return Plan(start, tuple(wps))


# A person's replay moves the lid with the plan; the robot needs a strategy that works in physics.
laptop_plan = per_embodiment({"human": _laptop_plan_person, "robot": _laptop_plan_robot})


def laptop_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    place = arr.placements["laptop"]
    hinge = world_point(place, (0.11, 0.0, 0.016))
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


def _dice_plan_person(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Press down on the near top edge of the die and push it forward so it rolls over (the
    kinematic replay rolls the die as planned)."""
    place = arr.placements["dice"]
    half = 0.03
    start = start_waypoint(style, rng)
    R = grasp_rotation(style.yaw_bias, style.press_pitch + rng.normal(0.0, 0.03))
    point = HandPose("point", 1.0)
    edge = np.array([place.x - half * 0.6, place.y, 2 * half])
    above = edge + np.array([-0.02, 0.0, 0.07])
    touch = edge + np.array([0.0, 0.0, 0.001])
    # the fingertip follows the rolling die's top-near edge: pivot at the far bottom edge
    wps: list[Waypoint] = approach_and_touch(R, start, above, touch, point, style)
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


# Where the robot's fingertip pushes the die: on the face towards the user, this high and this far
# inside it (the position servos press), so that the push tips the die instead of riding over its
# top edge. It first presses the top (2 mm in, 8 mm from the near edge) and comes down the near
# face to the push point: the rubric's "show press" is a 1 cm descent while touching the die.
_DICE_PUSH_HEIGHT = 0.045
_DICE_PUSH_INSIDE = 0.003
_DICE_TOP_IN = 0.008
_DICE_TOP_DOWN = 0.002


def _dice_plan_robot(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Press the die's top by its near edge, come down its near face and carry the fingertip round
    the die's far bottom edge, a quarter turn: the die tips over that edge (past 45 degrees it falls
    by itself) and the fingertip ends pressing on its new top."""
    place = arr.placements["dice"]
    half = 0.03
    start = start_waypoint(style, rng)
    # push along the face normal that points most away from the user (the die's yaw is drawn)
    normals = [
        np.array([math.cos(place.yaw + k * math.pi / 2), math.sin(place.yaw + k * math.pi / 2), 0.0])
        for k in range(4)
    ]
    d = max(normals, key=lambda n: float(n[0]))
    R = grasp_rotation(math.atan2(d[1], d[0]), style.press_pitch + rng.normal(0.0, 0.03))
    point = HandPose("point", 1.0)
    centre = np.array([place.x, place.y, 0.0])
    push = centre - (half - _DICE_PUSH_INSIDE) * d + np.array([0.0, 0.0, _DICE_PUSH_HEIGHT])
    top = centre - (half - _DICE_TOP_IN) * d + np.array([0.0, 0.0, 2 * half - _DICE_TOP_DOWN])
    wps: list[Waypoint] = approach_and_touch(R, start, top + np.array([0.0, 0.0, 0.06]), top, point, style)
    off_edge = centre - (half + 0.008) * d + np.array([0.0, 0.0, 2 * half - 0.004])
    wps += [
        Waypoint(pose(R, top), point, 0.4, "press_top", frame="tip", hold=0.2),
        Waypoint(pose(R, off_edge), point, 0.5, "off_edge", frame="tip"),
        Waypoint(pose(R, push), point, 0.5, "on_face", frame="tip"),
    ]
    pivot = centre + half * d
    axis = np.cross(np.array([0.0, 0.0, 1.0]), d)
    for k, angle in enumerate((0.35, 0.8, math.pi / 2)):
        p = pivot + Rotation.from_rotvec(angle * axis).as_matrix() @ (push - pivot)
        wps.append(Waypoint(pose(R, p), point, 0.6, f"press{k}", frame="tip"))
    last = wps[-1].T_world_frame[:3, 3]
    wps.append(
        Waypoint(pose(R, last + np.array([-0.04, 0.0, 0.08])), OPEN, 1.0, "retreat", frame="tip", hold=0.3)
    )
    return Plan(start, tuple(wps))


dice_plan = per_embodiment({"human": _dice_plan_person, "robot": _dice_plan_robot})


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
