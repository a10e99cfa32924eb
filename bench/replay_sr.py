"""Replay success per human task: how robot-executable the transformed human data is (issue 25).

    .venv/bin/python bench/replay_sr.py [--workspace .] [--out /tmp/replay] [--params params.yaml]
    .venv/bin/python bench/replay_sr.py --rollouts data/evaluate/replay   # an existing run, no sim

Runs ``motiontrans evaluate --policy replay`` on a workspace's prepared, raw and calibration data
into ``--out`` (outside the repo: the stage's own output stays the lead's), or reads an existing
run's rollouts, and prints per task: rollouts, successes, SR, mean Score, how many rollouts
released the object, and for each failure its first missed rubric stage and the replay's start
trim. Prints readable lines, then ONE JSON object on the last line.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections import defaultdict
from pathlib import Path
from typing import Any


def summarise(rows: list[dict[str, Any]]) -> dict[str, dict[str, Any]]:
    """Per task: rollouts, successes, sr, score, released, failures (session, first missed stage)."""
    out: dict[str, dict[str, Any]] = defaultdict(
        lambda: {"rollouts": 0, "successes": 0, "score": 0.0, "released": 0, "failures": []}
    )
    for r in rows:
        t = out[r["task"]]
        t["rollouts"] += 1
        t["successes"] += int(bool(r["success"]))
        t["score"] += float(r["score"])
        t["released"] += int(r.get("release_height_m") is not None)
        if not r["success"]:
            missed = next((s["name"] for s in r["stages"] if not s["achieved"]), "")
            t["failures"].append(
                {"session": r["session_id"], "first_missed": missed, "failure": r["failure"]}
            )
    for t in out.values():
        t["sr"] = t["successes"] / t["rollouts"]
        t["score"] = t["score"] / t["rollouts"]
    return dict(sorted(out.items()))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workspace", type=Path, default=Path("."))
    ap.add_argument("--params", type=Path, default=None, help="default: the workspace's params.yaml")
    ap.add_argument("--out", type=Path, default=Path("/tmp/motiontrans-bench-replay"))
    ap.add_argument("--rollouts", type=Path, default=None, help="an existing replay run folder")
    args = ap.parse_args(argv)
    run_dir = args.rollouts
    if run_dir is None:
        from motiontrans.config import load_params
        from motiontrans.evaluate.run import EvaluateConfig, ReplayInputs, evaluate

        ws = args.workspace
        config = load_params(args.params or ws / "params.yaml", "evaluate", EvaluateConfig)
        import dataclasses

        config = dataclasses.replace(config, policy="replay")
        evaluate(
            config,
            args.out,
            replay=ReplayInputs(ws / "data/prepared", ws / "data/raw", ws / "data/calibration"),
        )
        run_dir = args.out
    import pyarrow.parquet as pq

    rows = pq.read_table(run_dir / "rollouts.parquet").to_pylist()
    tasks = summarise([r for r in rows if r.get("embodiment", "human") == "human"])
    for name, t in tasks.items():
        print(
            f"{name:16s} rollouts {t['rollouts']:2d}  SR {t['sr']:.2f}  Score {t['score']:.3f}  "
            f"released {t['released']}/{t['rollouts']}"
        )
        for f in t["failures"]:
            print(f"    {f['session']}: first missed stage {f['first_missed']} ({f['failure']})")
    mean_sr = sum(t["sr"] for t in tasks.values()) / len(tasks) if tasks else 0.0
    print(f"mean SR over {len(tasks)} human tasks: {mean_sr:.2f}")
    print(json.dumps({"run": str(run_dir), "mean_sr": mean_sr, "tasks": tasks}, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
