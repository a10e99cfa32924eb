"""Success Rate and Motion Progress Score, per task and averaged: the one summary that the sim
evaluator and the real-robot rubric sheet (``eval-sheet``) both write, so that their figures sit side
by side in ``dvc exp show``.

``metrics.json`` layout (version 1)::

    {"version": 1,
     "mean": {"human_sr", "human_score", "human_tasks", "robot_sr", "robot_score", "robot_tasks"},
     "tasks": {<task>: {"embodiment", "rollouts", "sr", "score"}}}

The means are over tasks (each task weighs the same, as in the paper's tables), separately for the
human tasks (the zero-shot figure) and the robot tasks. A side with no task evaluated has null means.

The sim evaluation (``release_heights=True``) adds two keys per task, from the rollouts' traces
(:func:`release_height`; the real-robot sheet has no trace and writes the layout above)::

    "tasks": {<task>: {..., "release_height_m", "releases"}}

``releases``: how many rollouts released the task's held object; ``release_height_m``: the mean
release height over those rollouts (null when none did, and for every task that is no pick-place).

Rollouts that carry clamp counts (the sim evaluation's: :class:`RolloutOutcome` ``clamps`` and
``unreachable_ticks``) add four more::

    "tasks": {<task>: {..., "clamps", "clamps_mean", "unreachable_ticks", "unreachable_ticks_mean"}}

``clamps``: the task's ticks, over all its rollouts, at which the safety box changed the command
(any reason); ``unreachable_ticks``: those at which the env sent an unreachable command's arm to
the nearest reachable pose instead; ``*_mean``: per rollout.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motiontrans.io import write_bytes_atomic, write_json_atomic
from motiontrans.sim.progress import ProgressReport, Trace
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.tasks.base import Task
from motiontrans.sim.tasks.common import object_bottom

METRICS_VERSION = 1
# Height of the table top in the sim world (motiontrans.sim.scenes: the table's top is at z = 0;
# prop placements and the rubrics' support and rim heights are measured from it).
TABLE_TOP_Z = 0.0


def release_height(task: Task, trace: Trace | None) -> float | None:
    """Placement height (m) of a pick-place task's held object (its ``object`` role): the height
    above the table top of the object's lowest point (:func:`~motiontrans.sim.tasks.common.object_bottom`
    of its pose) at the tick the hand lets it go, the last tick of the last held interval of that
    object in the trace. None when the task is no pick-place, the object was never held, or it is
    still held at the trace's end."""
    if trace is None or task.skill != "pick_place" or len(trace) == 0:
        return None
    obj = task.prop("object")
    held = trace.held_mask(obj.name)
    if not held.any() or held[-1]:
        return None
    last = int(np.flatnonzero(held)[-1])  # the last held tick; the one after it is released
    return object_bottom(obj, trace.poses[obj.name][last]) - TABLE_TOP_Z


@dataclass(frozen=True)
class RolloutOutcome:
    """One scored rollout: what a rubric says about one attempt at one arrangement."""

    task: str
    seed: int
    report: ProgressReport
    failure: str = ""  # "" when successful; else a short reason ("timeout", "unreachable", ...)
    extra: Mapping[str, Any] = field(default_factory=dict)
    release_height_m: float | None = None  # release_height of the rollout's trace (sim only)
    clamps: int | None = None  # ticks the safety box changed the command (sim only)
    unreachable_ticks: int | None = None  # ticks the env clamped an unreachable command (sim only)

    @property
    def success(self) -> bool:
        return self.report.success

    @property
    def score(self) -> float:
        return self.report.score


def _mean(values: list[float]) -> float | None:
    return sum(values) / len(values) if values else None


def _counts(rows: list[RolloutOutcome]) -> dict[str, Any]:
    """Total and per-rollout mean of the clamp counts (a rollout without them counts 0)."""
    out: dict[str, Any] = {}
    for key in ("clamps", "unreachable_ticks"):
        total = sum(getattr(r, key) or 0 for r in rows)
        out[key] = total
        out[f"{key}_mean"] = total / len(rows)
    return out


def summarize(outcomes: Iterable[RolloutOutcome], *, release_heights: bool = False) -> dict[str, Any]:
    """The metrics.json mapping of a set of rollouts (tasks sorted by name); ``release_heights``:
    with each task's ``release_height_m`` and ``releases``; rollouts with clamp counts: with the
    task's (see the module docstring)."""
    by_task: dict[str, list[RolloutOutcome]] = {}
    for outcome in outcomes:
        by_task.setdefault(outcome.task, []).append(outcome)
    tasks: dict[str, dict[str, Any]] = {}
    for name in sorted(by_task):
        rows = by_task[name]
        tasks[name] = {
            "embodiment": TASKS.get(name).embodiment,
            "rollouts": len(rows),
            "sr": sum(r.success for r in rows) / len(rows),
            "score": sum(r.score for r in rows) / len(rows),
        }
        if release_heights:
            heights = [r.release_height_m for r in rows if r.release_height_m is not None]
            tasks[name]["release_height_m"] = _mean(heights)
            tasks[name]["releases"] = len(heights)
        if any(r.clamps is not None or r.unreachable_ticks is not None for r in rows):
            tasks[name].update(_counts(rows))
    mean: dict[str, Any] = {}
    for side in ("human", "robot"):
        chosen = [t for t in tasks.values() if t["embodiment"] == side]
        mean[f"{side}_sr"] = _mean([t["sr"] for t in chosen])
        mean[f"{side}_score"] = _mean([t["score"] for t in chosen])
        mean[f"{side}_tasks"] = len(chosen)
    return {"version": METRICS_VERSION, "mean": mean, "tasks": tasks}


def write_metrics(
    path: Path | str, outcomes: Iterable[RolloutOutcome], *, release_heights: bool = False
) -> dict[str, Any]:
    """Write metrics.json atomically (sorted keys, so equal results give equal bytes)."""
    metrics = summarize(outcomes, release_heights=release_heights)
    write_json_atomic(Path(path), metrics)
    return metrics


def write_bar_plot(path: Path | str, metrics: Mapping[str, Any], title: str) -> None:
    """``tasks.png``: SR and Score per task of a metrics.json mapping, as the sim evaluation and the
    real-robot sheet both write it (a PNG without timestamps: equal results, equal bytes)."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import numpy as np

    names = list(metrics["tasks"])
    x = np.arange(len(names))
    fig, ax = plt.subplots(figsize=(max(4.0, 0.7 * len(names) + 1.5), 3.2), dpi=100)
    ax.bar(x - 0.2, [metrics["tasks"][n]["sr"] for n in names], 0.4, label="SR")
    ax.bar(x + 0.2, [metrics["tasks"][n]["score"] for n in names], 0.4, label="Score")
    ax.set_xticks(x, names, rotation=35, ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8)
    fig.tight_layout()
    buf = io.BytesIO()
    fig.savefig(buf, format="png", metadata={"Software": None})
    plt.close(fig)
    write_bytes_atomic(Path(path), buf.getvalue())
