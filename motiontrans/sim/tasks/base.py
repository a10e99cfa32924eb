"""The task type, the embodiment styles and the task registry (:data:`TASKS`)."""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

from motiontrans.registry import Registry
from motiontrans.sim import props as P
from motiontrans.sim.motion import Waypoint
from motiontrans.sim.progress import ProgressReport, Stage, Trace, check_rubric, score
from motiontrans.sim.world import Placement

TaskEmbodiment = Literal["human", "robot"]

# Workspace where task props are placed (world frame, see motiontrans.workspace).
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


# A task's scripted demonstrator: the plan of one arrangement for one embodiment's style.
PlanFn = Callable[[Task, Arrangement, np.random.Generator, Style], Plan]

TASKS: Registry[Task] = Registry("task")


def register(task: Task) -> Task:
    check_rubric(task.rubric)
    TASKS.add(task.name, task)
    return task


def tasks_for(embodiment: str) -> list[str]:
    return [name for name in TASKS if TASKS.get(name).embodiment == embodiment]
