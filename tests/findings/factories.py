"""Synthetic metrics.json files for every run of the findings set."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

from motiontrans.findings.experiments import (
    EVALUATIONS,
    EXPERIMENTS,
    HUMAN_TASKS,
    ROBOT_TASKS,
    SEEDS,
    Experiment,
)

# (experiment, seed, task) -> (sr, score)
Figures = Callable[[str, int, str], tuple[float, float]]


def metrics_for(exp: Experiment, seed: int, figures: Figures, rollouts: int = 10) -> dict:
    """A metrics.json (evaluate.metrics layout) over every task of the set."""
    tasks = {
        task: {"embodiment": side, "rollouts": rollouts, "sr": sr, "score": score}
        for side, names in (("human", HUMAN_TASKS), ("robot", ROBOT_TASKS))
        for task in names
        for sr, score in [figures(exp.name, seed, task)]
    }
    if exp.name.startswith("bucket-"):  # the mechanism study's runs carry release heights
        tasks["bread_bucket"].update(release_height_m=(10 + seed) / 100, releases=10 - seed)
    return {"version": 1, "mean": {}, "tasks": tasks}


def write_set(root: Path, figures: Figures, skip: str | None = None) -> Path:
    """``root/<run>/<metrics path>`` for every experiment x seed (but the run ``skip``)."""
    for exp in EXPERIMENTS:
        for seed in SEEDS:
            if exp.run_name(seed) == skip:
                continue
            path = root / exp.run_name(seed) / EVALUATIONS.get(exp.evaluation).metrics
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(json.dumps(metrics_for(exp, seed, figures)))
    return root
