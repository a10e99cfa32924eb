"""Success rate against training time: one training run, snapshotted every ``--every`` steps, each
snapshot (its EMA weights) evaluated in simulation while the run goes on.

    .venv/bin/python bench/learn_curve.py --params params.yaml --dataset data/dataset \
        --out docs/findings/learn/runs/<name> --every 3000

The run is the train stage's own (``motiontrans.train.loop.train`` with the params' ``train``,
``policy``, ``loader`` and ``prepare`` sections), resumed segment by segment (``stop_after``), so
the final weights are those of one uninterrupted run. Each snapshot is written as a policy folder
(``snapshots/step-<k>``) and evaluated by ``motiontrans evaluate`` with the params' ``evaluate``
section in a child process. ``curve.json`` collects, per snapshot, the training wall time up to it
(seconds of this script's training segments, evaluation excluded) and the evaluation's SR per task;
``curve.png`` plots it. Wall times are measured on a shared machine: read them as a budget, not a
benchmark.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

from motiontrans.policy.kernels import torch_runtime

torch_runtime()

from motiontrans.config import load_params  # noqa: E402
from motiontrans.dataset.loader import LoaderConfig, ShardDataset  # noqa: E402
from motiontrans.dataset.prepare import PrepareConfig  # noqa: E402
from motiontrans.io import atomic_dir, write_json_atomic  # noqa: E402
from motiontrans.policy.checkpoint import dataset_fingerprint, write_policy_files  # noqa: E402
from motiontrans.policy.policy import policy_metadata  # noqa: E402
from motiontrans.train.config import TrainConfig  # noqa: E402
from motiontrans.train.loop import run_key, train  # noqa: E402
from motiontrans.train.state import load_state  # noqa: E402


def export_snapshot(
    state_dir: Path,
    folder: Path,
    dataset_dir: Path,
    config: TrainConfig,
    loader: LoaderConfig,
    prepare: PrepareConfig,
) -> None:
    """The resume state's weights as a policy folder that ``Policy.from_checkpoint`` loads."""
    image_transform = prepare.transform()
    key = run_key(config, loader, image_transform, dataset_fingerprint(dataset_dir))
    state = load_state(state_dir, key)
    if state is None:
        raise SystemExit(f"{state_dir}: no resume state of this run")
    dataset = ShardDataset(dataset_dir, loader)
    meta = policy_metadata(dataset, config.policy, image_transform, pretrained=False)
    meta["training"] = {"steps": state.step, "seed": config.seed, "snapshot_of": config.steps}
    with atomic_dir(folder) as tmp:
        write_policy_files(tmp, state.model, state.ema, meta)


def evaluate_async(params: Path, model: Path, out: Path) -> subprocess.Popen[bytes]:
    code = "from commands.cli import main; main()"
    args = [sys.executable, "-c", code, "evaluate", "--model", str(model), "--out", str(out)]
    args += ["--params", str(params)]
    log = open(out.with_suffix(".log"), "wb")  # noqa: SIM115 - closed with the process
    return subprocess.Popen(args, stdout=log, stderr=subprocess.STDOUT, env=os.environ.copy())


def plot(curve: list[dict], path: Path, title: str) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    curve = [c for c in curve if "tasks" in c]  # evaluated snapshots only
    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    minutes = [c["train_s"] / 60 for c in curve]
    tasks = sorted({t for c in curve for t in c.get("tasks", {})})
    for task in tasks:
        ax.plot(
            minutes, [c["tasks"].get(task, float("nan")) for c in curve], marker=".", alpha=0.6, label=task
        )
    ax.plot(minutes, [c.get("robot_sr", float("nan")) for c in curve], "k-", lw=2.5, marker="o", label="mean")
    ax.axhline(0.8, color="grey", ls="--", lw=1)
    ax.set_xlabel("training wall time (min, 2 shared CPU cores)")
    ax.set_ylabel("SR on held-out arrangements")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title(title)
    ax.legend(fontsize=7, ncol=2)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def plot_candidates(runs: dict[str, list[dict]], path: Path) -> None:
    """Mean robot SR against training wall time (solid) and CPU time (dotted), one colour per
    candidate run (``{label: curve}``), evaluated snapshots only."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(7, 4), dpi=110)
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    for (label, curve), colour in zip(runs.items(), colours, strict=False):  # up to 10 runs
        done = [c for c in curve if "robot_sr" in c]
        sr = [c["robot_sr"] for c in done]
        ax.plot([c["train_s"] / 60 for c in done], sr, "-o", color=colour, label=f"{label} (wall)")
        ax.plot(
            [c["train_cpu_s"] / 60 for c in done], sr, ":", color=colour, alpha=0.6, label=f"{label} (CPU)"
        )
        for c in done:
            ax.annotate(
                f"{c['step']}",
                (c["train_s"] / 60, c["robot_sr"]),
                fontsize=6,
                xytext=(2, 3),
                textcoords="offset points",
            )
    ax.axhline(0.8, color="grey", ls="--", lw=1)
    ax.axvline(60, color="grey", ls=":", lw=1)
    ax.set_xlabel("training time (min; 2 shared CPU cores, one torch thread)")
    ax.set_ylabel("mean robot SR, held-out arrangements")
    ax.set_ylim(-0.03, 1.03)
    ax.set_title("learn preset candidates (labels: training step)")
    ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path)
    plt.close(fig)


def read_evaluation(entry: dict, out: Path) -> None:
    """The SR and Score per task of a finished evaluation folder into a curve entry."""
    metrics_file = out / "metrics.json"
    if not metrics_file.exists():
        entry["error"] = f"evaluation failed or unfinished, see {out.with_suffix('.log')}"
        return
    metrics = json.loads(metrics_file.read_text())
    entry.pop("error", None)
    entry["tasks"] = {t: v["sr"] for t, v in metrics["tasks"].items()}
    entry["scores"] = {t: v["score"] for t, v in metrics["tasks"].items()}
    entry["robot_sr"] = metrics["mean"]["robot_sr"]
    entry["robot_score"] = metrics["mean"]["robot_score"]


def replot(out: Path, title: str) -> None:
    """curve.json with every finished evaluation read in (a run stopped early), and its plot."""
    curve = json.loads((out / "curve.json").read_text())
    for entry in curve:
        read_evaluation(entry, out / "eval" / f"step-{entry['step']:06d}")
    curve = [e for e in curve if "robot_sr" in e]
    write_json_atomic(out / "curve.json", curve)
    plot(curve, out / "curve.png", title)
    for entry in curve:
        print(json.dumps(entry), flush=True)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", type=Path, default=Path("params.yaml"))
    parser.add_argument("--dataset", type=Path, default=Path("data/dataset"))
    parser.add_argument("--out", type=Path, required=True)
    parser.add_argument("--every", type=int, default=0, help="snapshot every this many steps")
    parser.add_argument("--title", default="")
    parser.add_argument(
        "--replot", action="store_true", help="only collect the finished evaluations into curve.json/png"
    )
    parser.add_argument(
        "--compare",
        nargs="+",
        metavar="LABEL=CURVE_JSON",
        help="only plot these runs' curve.json files together into --out (a .png path)",
    )
    args = parser.parse_args()
    if args.compare:
        runs = {}
        for item in args.compare:
            label, _, file = item.partition("=")
            runs[label] = json.loads(Path(file).read_text())
        plot_candidates(runs, args.out)
        return
    if args.replot:
        replot(args.out, args.title or args.out.name)
        return

    if args.every <= 0:
        parser.error("--every is required (a positive step count) to train")
    config = load_params(args.params, "train", TrainConfig, shared=("policy",))
    loader = load_params(args.params, "loader", LoaderConfig, shared=("chunking",))
    prepare = load_params(args.params, "prepare", PrepareConfig)
    args.out.mkdir(parents=True, exist_ok=True)
    state_dir = args.out / "train.state"
    curve_file = args.out / "curve.json"
    curve: list[dict] = json.loads(curve_file.read_text()) if curve_file.exists() else []
    running: list[tuple[dict, subprocess.Popen[bytes], Path]] = []
    train_s = curve[-1]["train_s"] if curve else 0.0
    train_cpu_s = curve[-1]["train_cpu_s"] if curve else 0.0  # this process's CPU seconds (all threads)
    done = curve[-1]["step"] if curve else 0

    def collect(block: bool) -> None:
        for entry, proc, out in list(running):
            if block:
                proc.wait()
            if proc.poll() is None:
                continue
            running.remove((entry, proc, out))
            read_evaluation(entry, out)
            write_json_atomic(curve_file, curve)
            plot(curve, args.out / "curve.png", args.title or args.out.name)
            print(json.dumps(entry), flush=True)

    while done < config.steps:
        target = min(config.steps, done + args.every)
        snapshot = args.out / "snapshots" / f"step-{target:06d}"
        t0, c0 = time.perf_counter(), time.process_time()
        if target < config.steps:  # a segment of the run: its state stays for the next one
            train(
                args.dataset,
                snapshot,
                config,
                loader,
                prepare.transform(),
                state_dir,
                stop_after=target,
                progress=False,
            )
            train_s += time.perf_counter() - t0
            train_cpu_s += time.process_time() - c0
            export_snapshot(state_dir, snapshot, args.dataset, config, loader, prepare)
        else:  # the last: the train stage's own policy folder (card, metrics, plots)
            train(args.dataset, snapshot, config, loader, prepare.transform(), state_dir, progress=False)
            train_s += time.perf_counter() - t0
            train_cpu_s += time.process_time() - c0
        done = target
        entry = {
            "step": done,
            "train_s": round(train_s, 1),
            "train_cpu_s": round(train_cpu_s, 1),
            "samples": done * config.batch_size,
        }
        curve.append(entry)
        write_json_atomic(curve_file, curve)
        print(json.dumps(entry), flush=True)
        out = args.out / "eval" / f"step-{done:06d}"
        out.parent.mkdir(parents=True, exist_ok=True)
        running.append((entry, evaluate_async(args.params, snapshot, out), out))
        collect(block=False)
    collect(block=True)


if __name__ == "__main__":
    main()
