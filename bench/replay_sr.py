"""Replay success per human task: how robot-executable the transformed human data is (issue 25).

    .venv/bin/python bench/replay_sr.py [--workspace .] [--out /tmp/replay] [--params params.yaml]
    .venv/bin/python bench/replay_sr.py --rollouts data/evaluate/replay   # an existing run, no sim
    .venv/bin/python bench/replay_sr.py --seeds 2 [--tasks a,b] [--out /tmp/replay-all]

``--seeds N``: every human task the simulator records (15 of the 30; the robot tasks have no human
take), N takes each (synth seed ``--seed``, small frames), made through the data half with the
workspace's params (``motiontrans.testing.replay``), then replayed: replay SR per task beside the
simulated person's own success (the replay can only be asked to succeed where the human demo does).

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


def human_successes(raw: Path) -> dict[str, bool]:
    """Session id -> whether the simulated person's own demo succeeded (its truth sidecar)."""
    return {
        p.name.removesuffix(".mcap.truth.json"): bool(json.loads(p.read_text()).get("success"))
        for p in sorted(raw.rglob("*-h*.mcap.truth.json"))
    }


def summarise(
    rows: list[dict[str, Any]], human_ok: dict[str, bool] | None = None
) -> dict[str, dict[str, Any]]:
    """Per task: rollouts, successes, sr, score, released, failures (session, first missed stage);
    with ``human_ok``: human_ok (takes whose human demo succeeded) and sr_where_human_ok."""
    out: dict[str, dict[str, Any]] = defaultdict(
        lambda: {"rollouts": 0, "successes": 0, "score": 0.0, "released": 0, "failures": []}
    )
    for r in rows:
        t = out[r["task"]]
        if human_ok is not None:
            ok = human_ok.get(r["session_id"].split(" ")[0], False)
            t["human_ok"] = t.get("human_ok", 0) + int(ok)
            t["successes_where_human_ok"] = t.get("successes_where_human_ok", 0) + int(ok and r["success"])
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
        if t.get("human_ok"):
            t["sr_where_human_ok"] = t.pop("successes_where_human_ok") / t["human_ok"]
        else:
            t.pop("successes_where_human_ok", None)
    return dict(sorted(out.items()))


def campaign(args: argparse.Namespace) -> tuple[Path, Path]:
    """--seeds: the human takes made and replayed under ``--out`` (the run folder, the raw folder)."""
    import dataclasses

    from motiontrans.config import load_params
    from motiontrans.evaluate.run import EvaluateConfig, evaluate
    from motiontrans.sim.tasks import TASKS
    from motiontrans.testing.replay import DataHalf, HumanCampaign, human_replay_inputs

    params = args.params or args.workspace / "params.yaml"
    names = (
        args.tasks.split(",")
        if args.tasks
        else [t for t in TASKS.names() if TASKS.get(t).embodiment == "human"]
    )
    inputs = human_replay_inputs(
        HumanCampaign(tuple(names), episodes=args.seeds, seed=args.seed),
        args.out / "campaign",
        DataHalf.from_params(params),
    )
    config = load_params(params, "evaluate", EvaluateConfig)
    config = dataclasses.replace(config, policy="replay", tasks=tuple(names), record=False)
    evaluate(config, args.out / "replay", replay=inputs)
    return args.out / "replay", inputs.raw


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workspace", type=Path, default=Path("."))
    ap.add_argument("--params", type=Path, default=None, help="default: the workspace's params.yaml")
    ap.add_argument("--out", type=Path, default=Path("/tmp/motiontrans-bench-replay"))
    ap.add_argument("--rollouts", type=Path, default=None, help="an existing replay run folder")
    ap.add_argument("--seeds", type=int, default=0, help="N: N synthetic takes of every human task")
    ap.add_argument("--seed", type=int, default=0, help="the synth seed of --seeds")
    ap.add_argument("--tasks", default="", help="with --seeds: comma-separated tasks (default: all human)")
    args = ap.parse_args(argv)
    run_dir = args.rollouts
    raw_dir = args.workspace / "data/raw"
    if args.seeds:
        run_dir, raw_dir = campaign(args)
    elif run_dir is None:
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
    human_ok = human_successes(raw_dir) if raw_dir.is_dir() else None
    tasks = summarise([r for r in rows if r.get("embodiment", "human") == "human"], human_ok)
    for name, t in tasks.items():
        demo = f"  human demo ok {t.get('human_ok', 0)}/{t['rollouts']}" if human_ok is not None else ""
        print(
            f"{name:18s} rollouts {t['rollouts']:2d}  SR {t['sr']:.2f}  Score {t['score']:.3f}  "
            f"released {t['released']}/{t['rollouts']}{demo}"
        )
        for f in t["failures"]:
            print(f"    {f['session']}: first missed stage {f['first_missed']} ({f['failure']})")
    mean_sr = sum(t["sr"] for t in tasks.values()) / len(tasks) if tasks else 0.0
    print(f"mean SR over {len(tasks)} human tasks: {mean_sr:.2f}")
    print(json.dumps({"run": str(run_dir), "mean_sr": mean_sr, "tasks": tasks}, sort_keys=True))
    return 0


if __name__ == "__main__":
    sys.exit(main())
