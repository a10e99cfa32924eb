"""Benchmark of policy rollouts in simulation: environment steps per second and where the time goes.

    .venv/bin/python bench/rollout.py [--model data/models/default] [--size 224x224] [--steps 400]
                                      [--full]

Measures, in one process (one core) at 20 Hz control with rendering at ``--size`` (and at the
evaluator's default 640x360): environment steps/s without a policy (the ``hold`` policy: physics,
IK, grasp assist, trace, rendering every tick), with the checkpoint's policy (``model``: +
inference every 8 policy steps), and with the policy but rendering only the frames it looks at
(what an evaluation without recordings does), each with the share of time in render, physics,
IK, trace and policy. From the per-step cost with 20 Hz rendering it estimates the worst case of
the paper's evaluation, 13 tasks x 10 arrangements all running to their time limit, on 2 worker
processes. ``--full`` also runs an evaluation for real (the simulator's human tasks the model
knows, 10 arrangements each, 2 workers, no recordings) and times it. Prints readable lines, then
ONE JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

TASK = "bread_bucket"
PAPER_TASKS = 13
ARRANGEMENTS = 10
WORKERS = 2


def _size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


class _EveryFrame:
    """A sink that wants every frame rendered (as a rollout recording does) and keeps none."""

    every_frame = True

    def start(self, env: object) -> None:
        pass

    def tick(self, env: object, image: object) -> None:
        pass

    def end(self, env: object, outcome: object) -> None:
        pass


def steps_per_second(
    policy_name: str, model: Path | None, size: tuple[int, int], steps: int, every_frame: bool
) -> dict[str, float]:
    """Roll out until ``steps`` environment steps are done (reset after each end). ``every_frame``:
    render at 20 Hz (else only the frames the policy looks at, every re-planning)."""
    from motiontrans.policy.kernels import torch_runtime

    torch_runtime(1)  # as the evaluation's workers (before the policy modules import torch)
    from motiontrans.evaluate.policies import PolicySpec, make_policy
    from motiontrans.evaluate.rollout import run_rollout
    from motiontrans.evaluate.run import EvaluateConfig
    from motiontrans.sim.env import MotionTransEnv

    policy = make_policy(PolicySpec(policy_name, checkpoint=model))
    # Costs, not success: an unreachable command does not end the measurement (the demo policy is
    # barely trained and would end every rollout after a few steps, leaving mostly reset cost).
    env = MotionTransEnv(TASK, width=size[0], height=size[1], unreachable_m=1e9)
    try:
        run_rollout(env, policy, EvaluateConfig().loop(), 0, options={"max_steps": 20})  # warm-up
        total = {"render": 0.0, "physics": 0.0, "ik": 0.0, "trace": 0.0, "policy": 0.0}
        done, wall, index = 0, 0.0, 0
        while done < steps:
            index += 1
            result = run_rollout(
                env,
                policy,
                EvaluateConfig().loop(),
                index,
                options={"max_steps": steps - done},
                sink=_EveryFrame() if every_frame else None,
            )
            done += result.steps
            wall += result.wall_s
            for key in total:
                total[key] += float(result.seconds.get(key, 0.0))
    finally:
        env.close()
    out = {"steps": done, "steps_per_s": done / wall, "ms_per_step": 1000 * wall / done}
    out.update({f"{k}_share": v / wall for k, v in total.items()})
    out["other_share"] = max(0.0, 1.0 - sum(v / wall for v in total.values()))
    return out


def mean_time_limit_steps(tasks: list[str]) -> float:
    """Mean time limit (steps) over the tasks' evaluation arrangements: 2x the longest scripted demo."""
    from motiontrans.sim.env import MotionTransEnv

    limits = []
    for task in tasks:
        env = MotionTransEnv(task, width=16, height=16, render_images=False)
        limits.append(max(env.draw(i).max_steps for i in range(ARRANGEMENTS)))
        env.close()
    return sum(limits) / len(limits)


def full_run(model: Path, size: tuple[int, int], tasks: list[str]) -> dict[str, float]:
    from motiontrans.evaluate.run import EvaluateConfig, evaluate

    config = EvaluateConfig(
        policy="model",
        tasks=tuple(tasks),
        arrangements=ARRANGEMENTS,
        workers=WORKERS,
        width=size[0],
        height=size[1],
        record=False,
    )
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        result = evaluate(config, tmp, checkpoint=model)
        wall = time.perf_counter() - t0
    steps = sum(r.result.steps for r in result.results)
    return {"tasks": len(tasks), "rollouts": len(result.results), "steps": steps, "wall_s": wall}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=Path("data/models/default"))
    parser.add_argument("--size", type=_size, default=(224, 224), help="rendered frame, WxH")
    parser.add_argument("--steps", type=int, default=400, help="environment steps per measurement")
    parser.add_argument("--full", action="store_true", help="also run 10 arrangements of every human task")
    args = parser.parse_args()

    from motiontrans.sim.tasks import tasks_for

    sizes = {"bench": args.size, "default": (640, 360)}
    out: dict[str, object] = {
        "bench": "rollout",
        "task": TASK,
        "model": str(args.model),
        "host": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "mujoco_gl": os.environ["MUJOCO_GL"],
        },
    }
    per_step_ms = 0.0
    for label, size in sizes.items():
        row: dict[str, object] = {"size": f"{size[0]}x{size[1]}"}
        modes = {
            "without_policy": ("hold", True),  # the environment alone, rendering at 20 Hz
            "with_policy": ("model", True),  # + the policy, rendering at 20 Hz (as when recording)
            "with_policy_lazy_render": ("model", False),  # rendering only what the policy looks at
        }
        for key, (name, every) in modes.items():
            m = steps_per_second(name, args.model if name == "model" else None, size, args.steps, every)
            row[key] = {k: round(v, 4) for k, v in m.items()}
            if label == "bench" and key == "with_policy":
                per_step_ms = m["ms_per_step"]
        out[label] = row
        print(f"{label}: {row}", flush=True)
    human = tasks_for("human")
    limit = mean_time_limit_steps(human)
    worst_s = PAPER_TASKS * ARRANGEMENTS * limit * per_step_ms / 1000 / WORKERS
    out["paper_evaluation_estimate"] = {
        "tasks": PAPER_TASKS,
        "arrangements": ARRANGEMENTS,
        "workers": WORKERS,
        "mean_time_limit_steps": round(limit, 1),
        "worst_case_minutes": round(worst_s / 60, 2),
        "goal_minutes": 15,
    }
    print(f"estimate: {out['paper_evaluation_estimate']}", flush=True)
    if args.full:
        from motiontrans.policy.checkpoint import read_metadata

        known = [t for t in human if t in read_metadata(args.model)["tasks"]]
        run = full_run(args.model, args.size, known)
        out["full_run"] = {k: round(v, 2) if isinstance(v, float) else v for k, v in run.items()}
        print(f"full run: {out['full_run']}", flush=True)
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
