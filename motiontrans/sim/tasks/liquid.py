"""Pouring liquids: milk into the yellow pan (human) and cola into the red cup (robot).

The liquid is an **approximation**: a dozen rigid spheres (:func:`motiontrans.sim.props.liquid`)
stacked in an open vessel. Tipping the vessel lets them roll out of its mouth; the rubric counts
the spheres that end inside the target. In robot worlds physics moves them; the kinematic human
executor places them where the plan says (in the vessel while it is carried, in the target after
the pour).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.geometry import FloatArray, invert
from motiontrans.sim import props as P
from motiontrans.sim.motion import HandPose, Waypoint, grasp_rotation, pose, travel_time
from motiontrans.sim.progress import Stage, Trace
from motiontrans.sim.tasks.base import REACH_DISTANCE, WORK_X, Arrangement, Plan, Style, Task
from motiontrans.sim.tasks.common import (
    Slot,
    lifted_while_held,
    min_distance,
    opposite_sides,
    per_embodiment,
    sample_slots,
    start_waypoint,
    tilt,
)
from motiontrans.sim.tasks.pour import RobotPour, robot_side_pour
from motiontrans.sim.world import Placement

PARTICLES = P.particle_rest()
POUR_TURN = math.radians(165.0)  # hand turn about its finger axis at the pour (tips the vessel ~120 deg)
SIDE_YAW = 0.3  # fingers' heading for the side grasp (rad, left of straight ahead)
SHOW_ROTATION = math.radians(30.0)
# The robot holds the vessel this far below its mouth: lower, its thumb (back beside the index, 7-8
# cm above the grasp point) came down on the rim.
ROBOT_GRASP_BELOW_MOUTH = 0.05
# Tipped 125 deg, spheres stayed jammed in the vessel (they slide, they cannot roll); steeper and
# held longer, they leave it.
ROBOT_TIP = math.radians(150.0)
ROBOT_POUR_HOLD = 2.0
# Tipped in one go, the spheres left the mouth while it swept in from the right, 5-10 cm short of
# the cup: first tipped to where nothing spills yet, the mouth already over the cup.
ROBOT_PRE_TIP = math.radians(95.0)
# Held tipped, the vessel turns 14-18 deg further in the hand (the grasp weld's compliance under the
# fingers' and the vessel's load): aimed without it, the mouth ended 5-6 cm right of the aim.
ROBOT_DROOP = math.radians(15.0)

LIQUID_RUBRIC = (
    Stage("reach_grasp", 1, "show reach-grasp"),
    Stage("grasp", 1, "successful grasp"),
    Stage("show_rotation", 2, "show rotation"),
    Stage("pour", 2, "successful pouring (a quarter of the liquid in the target)"),
    Stage("pour_most", 2, "most of the liquid in the target (three quarters)"),
)


@dataclass(frozen=True)
class LiquidSpec:
    vessel: P.Prop
    liquid: P.Prop
    target: P.Prop


LIQUID_SPECS: dict[str, LiquidSpec] = {}


def liquid_arrange(task: Task, rng: np.random.Generator) -> Arrangement:
    spec = LIQUID_SPECS[task.name]
    obj_y, tgt_y = opposite_sides(rng)
    slots = sample_slots(
        rng,
        [
            Slot(spec.target.name, spec.target.radius, WORK_X, tgt_y, (-math.pi, math.pi)),
            Slot(spec.vessel.name, spec.vessel.radius, WORK_X, obj_y, (-math.pi, math.pi)),
        ],
        gap=0.08,
    )
    # the particles' parent stands where the vessel stands: at rest they fill its bottom
    return Arrangement({**slots, spec.liquid.name: slots[spec.vessel.name]})


def _particle_offsets(place: Placement, world_points: FloatArray) -> FloatArray:
    """Joint values (slide offsets in the liquid's frame) that put the particles at world points."""
    local = (invert(place.matrix()) @ np.c_[world_points, np.ones(len(world_points))].T).T[:, :3]
    return local - PARTICLES


def _joints(spec: LiquidSpec, offsets: FloatArray) -> dict[str, float]:
    names = spec.liquid.joints
    return {name: float(v) for name, v in zip(names, offsets.ravel(), strict=True)}


def _liquid_plan_person(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """Top grasp, lift, carry beside the target, tip the vessel about the world x axis until its mouth
    points down over the target, hold while it empties, tip back and move off holding it."""
    spec = LIQUID_SPECS[task.name]
    vp, tp = arr.placements[spec.vessel.name], arr.placements[spec.target.name]
    start = start_waypoint(style, rng)
    # a side grasp (palm against the vessel, fingers pointing forward), so that turning the hand
    # about its own finger axis (the arm's last joint) tips the vessel sideways past horizontal
    R = grasp_rotation(SIDE_YAW + rng.normal(0.0, 0.04), 0.1 + rng.normal(0.0, 0.02), roll=math.pi / 2)
    g = np.array([vp.x, vp.y, spec.vessel.grasp_z])
    T_vessel0 = vp.matrix()
    T_grasp_vessel = invert(pose(R, g)) @ T_vessel0
    mouth_local = np.array([0.0, 0.0, spec.vessel.height - spec.vessel.grasp_z])
    towards = np.array([tp.x - vp.x, tp.y - vp.y, 0.0])
    turns = [R @ Rotation.from_euler("x", s * POUR_TURN).as_matrix() for s in (1.0, -1.0)]
    # of the two turns, the one that swings the mouth towards the target
    R_pour = max(turns, key=lambda Rp: float((Rp @ (R.T @ mouth_local)) @ towards))
    mouth_off = R_pour @ (R.T @ mouth_local)  # grasp point -> mouth once tipped (world)
    # mouth a little inside the target's near half, above the rim
    back = -towards / max(float(np.linalg.norm(towards)), 1e-9)
    aim = np.array([tp.x, tp.y, spec.target.rim_z + 0.05]) + 0.25 * spec.target.inner_radius * back
    over = aim - mouth_off
    carry = np.array([over[0], over[1], max(over[2], g[2] + 0.1)])
    lift = g + np.array([0.0, 0.0, 0.1])
    pre = g - 0.08 * R[:, 2] + np.array([0.0, 0.0, 0.03])  # backed off along the palm normal
    hold = HandPose("grasp", 0.62)
    wd = spec.vessel.grasp_width

    def inside(T_grasp: FloatArray) -> dict[str, float]:
        T_vessel = T_grasp @ T_grasp_vessel
        pts = (T_vessel @ np.c_[PARTICLES, np.ones(len(PARTICLES))].T).T[:, :3]
        return _joints(spec, _particle_offsets(vp, pts))

    landed_local = P.particle_rest(layers=1, per_side=math.ceil(math.sqrt(len(PARTICLES))), pitch=0.015)
    landed = landed_local[: len(PARTICLES)] + np.array([tp.x, tp.y, spec.target.support_z - 0.006])
    landed_j = _joints(spec, _particle_offsets(vp, landed))
    high = pre + np.array([0.0, 0.0, 0.1])  # come down beside the vessel, not through it
    wps = (
        Waypoint(
            pose(R, high),
            HandPose("open", 0.8),
            travel_time(start.T_world_frame[:3, 3], high, style.speed, 1.2),
            "approach",
            width=wd,
        ),
        Waypoint(
            pose(R, pre),
            HandPose("open", 0.8),
            travel_time(high, pre, style.slow_speed, 0.8),
            "descend",
            width=wd,
        ),
        Waypoint(
            pose(R, g),
            HandPose("open", 1.0),
            travel_time(pre, g, style.slow_speed, 0.9),
            "pregrasp",
            width=wd,
        ),
        Waypoint(pose(R, g), hold, 1.0, "grasp", hold=0.3, event="attach", prop=spec.vessel.name, width=wd),
        Waypoint(pose(R, lift), hold, 0.9, "lift", width=wd, joints=inside(pose(R, lift))),
        Waypoint(
            pose(R, carry),
            hold,
            travel_time(lift, carry, style.speed, 1.2),
            "transport",
            width=wd,
            joints=inside(pose(R, carry)),
        ),
        Waypoint(pose(R_pour, over), hold, 1.6, "pour", hold=1.0, width=wd, joints=landed_j),
        Waypoint(pose(R, carry), hold, 1.2, "unpour", width=wd),
        Waypoint(pose(R, carry + np.array([-0.04, 0.0, 0.04])), hold, 0.8, "retreat", width=wd, hold=0.2),
    )
    return Plan(start, wps)


def _liquid_plan_robot(task: Task, arr: Arrangement, rng: np.random.Generator, style: Style) -> Plan:
    """The side-grasp pour of :func:`~motiontrans.sim.tasks.pour.robot_side_pour`, the vessel held
    high, tipped past horizontal with its mouth over the target's near half, held while it empties,
    then tipped back and carried off."""
    spec = LIQUID_SPECS[task.name]
    vp, tp = arr.placements[spec.vessel.name], arr.placements[spec.target.name]
    start = start_waypoint(style, rng)
    # the mouth low over the target's right half: the vessel is held right of the target (carried
    # over it when it stood on the left) and tipped leftwards; the spheres leave the mouth moving
    # left and land 2-4 cm left of it
    aim = np.array([tp.x, tp.y - 0.5 * spec.target.inner_radius, spec.target.rim_z + 0.035])
    grasp_z = spec.vessel.height - ROBOT_GRASP_BELOW_MOUTH
    pour = RobotPour(
        spec.vessel.name,
        vp,
        grasp_z,
        spec.vessel.height,
        spec.vessel.grasp_width,
        aim,
        ROBOT_TIP,
        pour_s=1.6,
        pour_hold=ROBOT_POUR_HOLD,
        carry_above=0.05,
        # lifted over the target's rim when it is in the way; brought upright beside it, low (high
        # over it, near the robot's base, the elbow was at its limit), then tipped over it
        carry_z=spec.target.rim_z + grasp_z + 0.04 if vp.y > tp.y else 0.0,
        carry_right_of=tp.y - spec.target.radius,
        pre_tip=ROBOT_PRE_TIP,
        droop=ROBOT_DROOP,
    )
    wps = robot_side_pour(pour, start, rng, style)
    end = wps[-1].T_world_frame[:3, 3] + np.array([0.0, 0.0, 0.04])
    wps.append(
        dataclasses.replace(
            wps[-1],
            T_world_frame=pose(wps[-1].T_world_frame[:3, :3], end),
            duration=0.8,
            label="retreat",
            hold=0.2,
        )
    )
    return Plan(start, tuple(wps))


liquid_plan = per_embodiment({"human": _liquid_plan_person, "robot": _liquid_plan_robot})


def particle_positions(spec: LiquidSpec, arr: Arrangement, trace: Trace) -> FloatArray:
    """(N ticks, particles, 3) world positions of the liquid's spheres."""
    offsets = np.stack([trace.joint(j) for j in spec.liquid.joints], axis=1).reshape(len(trace), -1, 3)
    local = offsets + PARTICLES
    T = arr.placements[spec.liquid.name].matrix()
    return local @ T[:3, :3].T + T[:3, 3]


def in_target(spec: LiquidSpec, arr: Arrangement, points: FloatArray) -> np.ndarray:
    tp = arr.placements[spec.target.name]
    inside = spec.target.inside((tp.x, tp.y, tp.yaw), points[:, :2])
    return inside & (points[:, 2] <= spec.target.rim_z)


def liquid_stages(task: Task, arr: Arrangement, trace: Trace) -> dict[str, bool]:
    if len(trace) == 0:
        return {}
    spec = LIQUID_SPECS[task.name]
    vp = arr.placements[spec.vessel.name]
    held = trace.held_mask(spec.vessel.name)
    share = float(np.mean(in_target(spec, arr, particle_positions(spec, arr, trace)[-1])))
    return {
        "reach_grasp": min_distance(trace.grasp(), np.array([vp.x, vp.y, spec.vessel.grasp_z]))
        <= REACH_DISTANCE,
        "grasp": lifted_while_held(trace, spec.vessel.name, 0.0, 0.02),
        "show_rotation": bool(np.any(held & (tilt(trace, spec.vessel.name) >= SHOW_ROTATION))),
        "pour": share >= 0.25,
        "pour_most": share >= 0.75,
    }


def liquid_success(task: Task, arr: Arrangement, trace: Trace) -> bool:
    return liquid_stages(task, arr, trace).get("pour_most", False)
