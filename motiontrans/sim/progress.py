"""Episode traces and the Motion Progress Score.

A :class:`Trace` is what the predicates see of an episode: per control tick, the hand's grasp
point and index fingertip, the commanded closure, which prop is held, the task props' poses, the
articulated props' joint values and whether the hand touches each task prop. Robot demos,
human demos and (later) policy rollouts all produce the same trace, so one set of predicates scores
them all.

Scoring (paper appendix, "Rubrics of Motion Progress Score"): a task's rubric is a list of stages
worth 1-2 points, 8 in total. Stages are scored **in order**: a stage counts only if it and every
stage before it is achieved (the rubric describes the progress of one motion, so a later stage
without the earlier ones is not progress). The score is the points collected divided by 8.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from motiontrans.geometry import FloatArray

RUBRIC_POINTS = 8


@dataclass(frozen=True)
class Stage:
    name: str
    points: int
    description: str


@dataclass(frozen=True)
class StageResult:
    name: str
    points: int
    achieved: bool
    counted: bool


@dataclass(frozen=True)
class ProgressReport:
    stages: tuple[StageResult, ...]
    success: bool

    @property
    def points(self) -> int:
        return sum(s.points for s in self.stages if s.counted)

    @property
    def score(self) -> float:
        return self.points / RUBRIC_POINTS

    def as_dict(self) -> dict[str, object]:
        return {
            "score": self.score,
            "points": self.points,
            "success": self.success,
            "stages": {
                s.name: {"points": s.points, "achieved": s.achieved, "counted": s.counted}
                for s in self.stages
            },
        }


def check_rubric(stages: Sequence[Stage]) -> None:
    total = sum(s.points for s in stages)
    if total != RUBRIC_POINTS:
        raise ValueError(f"rubric totals {total} points, expected {RUBRIC_POINTS}")
    if len({s.name for s in stages}) != len(stages):
        raise ValueError("rubric stage names must be unique")


def score(stages: Sequence[Stage], achieved: Mapping[str, bool], success: bool) -> ProgressReport:
    out = []
    ok = True
    for stage in stages:
        hit = bool(achieved.get(stage.name, False))
        ok = ok and hit
        out.append(StageResult(stage.name, stage.points, hit, ok))
    return ProgressReport(tuple(out), bool(success))


@dataclass
class Trace:
    """Per-tick samples of an episode (append with :meth:`add`, read the numpy views)."""

    prop_names: tuple[str, ...]
    joint_names: tuple[str, ...]
    t: list[float] = field(default_factory=list)
    grasp_point: list[FloatArray] = field(default_factory=list)
    tip_point: list[FloatArray] = field(default_factory=list)
    closure: list[float] = field(default_factory=list)
    held: list[str] = field(default_factory=list)
    poses: dict[str, list[FloatArray]] = field(default_factory=dict)
    joints: dict[str, list[float]] = field(default_factory=dict)
    touch: dict[str, list[bool]] = field(default_factory=dict)

    def add(
        self,
        t: float,
        grasp_point: FloatArray,
        tip_point: FloatArray,
        closure: float,
        held: str | None,
        poses: Mapping[str, FloatArray],
        joints: Mapping[str, float],
        touch: Mapping[str, bool],
    ) -> None:
        self.t.append(float(t))
        self.grasp_point.append(np.asarray(grasp_point, dtype=np.float64).copy())
        self.tip_point.append(np.asarray(tip_point, dtype=np.float64).copy())
        self.closure.append(float(closure))
        self.held.append(held or "")
        for name in self.prop_names:
            self.poses.setdefault(name, []).append(np.asarray(poses[name], dtype=np.float64).copy())
            self.touch.setdefault(name, []).append(bool(touch.get(name, False)))
        for name in self.joint_names:
            self.joints.setdefault(name, []).append(float(joints[name]))

    def __len__(self) -> int:
        return len(self.t)

    # numpy views ---------------------------------------------------------------------------------
    def pos(self, prop: str) -> FloatArray:
        """(N, 3) positions of a prop's origin."""
        return np.array([T[:3, 3] for T in self.poses[prop]])

    def up(self, prop: str) -> FloatArray:
        """(N, 3) the prop's +z axis in the world (tilt checks)."""
        return np.array([T[:3, 2] for T in self.poses[prop]])

    def held_mask(self, prop: str) -> np.ndarray:
        return np.array([h == prop for h in self.held], dtype=bool)

    def touch_mask(self, prop: str) -> np.ndarray:
        return np.array(self.touch[prop], dtype=bool)

    def joint(self, name: str) -> FloatArray:
        return np.array(self.joints[name])

    def grasp(self) -> FloatArray:
        return np.array(self.grasp_point)

    def tip(self) -> FloatArray:
        return np.array(self.tip_point)

    def release_index(self, prop: str) -> int | None:
        """Tick at which ``prop`` was last released (held -> not held), or None."""
        mask = self.held_mask(prop)
        idx = np.flatnonzero(mask[:-1] & ~mask[1:])
        return int(idx[-1] + 1) if len(idx) else None
