"""Training and inference speed of the policy on CPU: samples/s and data-wait share per encoder
preset, and the latency of one ``act`` call.

1. ``train``: the real training loop (``motiontrans.train.loop.train``) at batch ``--batch`` (32)
   for ``--steps`` steps, once per preset: ``small_cnn`` (the ``policy`` / ``train`` sections of
   params.yaml as they are) and ``dinov2_small`` (random init, at ``--dinov2-image-size``; it needs
   ``transformers``, and without it the preset is reported as skipped, never faked). Figures are the
   loop's own: ``samples_per_s`` and ``data_wait_share`` (the share of step time spent waiting for
   the batch), both over every step but the first (warm-up). Threads as the preset sets them
   (deterministic CPU mode: one torch thread; ``--threads`` overrides).
2. ``act``: one ``Policy.act`` call (``inference_steps`` DDIM steps, 16 in the preset) on the
   small-CNN checkpoint trained in 1., with torch at each of ``--act-threads`` (2 then 1), for a raw
   1280x720 camera frame (crop/resize + JPEG round trip included, as on a robot). ``--act-warmup``
   calls first, then p50/p95/mean over ``--act-calls`` calls.

Data: ``--dataset`` (shards, e.g. data/dataset, with params.yaml's ``prepare`` section matching it),
or by default synthetic sessions built through the real prepare + shards stages (textured frames,
640x360 raw, 224x224 shards). The machine may be shared: ``loadavg_1min`` is in the result; rerun
when it is high. The last line printed is one JSON object with every figure.

    .venv/bin/python bench/train.py [--steps 30] [--batch 32] [--act-calls 50] [--dataset DIR]
"""

from __future__ import annotations

import argparse
import importlib.util
import json
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from motiontrans.config import load_params  # noqa: E402
from motiontrans.contract.types import Observation  # noqa: E402
from motiontrans.dataset.loader import LoaderConfig, ShardDataset  # noqa: E402
from motiontrans.dataset.prepare import PrepareConfig  # noqa: E402
from motiontrans.dataset.schema import EMBODIMENTS  # noqa: E402
from motiontrans.dataset.shards import ShardsConfig  # noqa: E402
from motiontrans.policy.kernels import torch_threads  # noqa: E402
from motiontrans.policy.policy import Policy  # noqa: E402
from motiontrans.testing.dataset import default_trajectory, textured_image, write_session  # noqa: E402
from motiontrans.train.config import TrainConfig  # noqa: E402
from motiontrans.train.loop import train  # noqa: E402
from stages.prepare import run_prepare  # noqa: E402
from stages.shards import run_shards  # noqa: E402

PARAMS = ROOT / "params.yaml"
RAW_WIDTH, RAW_HEIGHT = 640, 360  # synthetic sessions (as bench/loader.py)
CAMERA_WIDTH, CAMERA_HEIGHT = 1280, 720  # the frame act() gets: a ZED2 HD720 image


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def build_shards(work: Path, episodes: int, frames: int, prepare: PrepareConfig) -> Path:
    """``episodes`` synthetic sessions (alternating human / robot, 4 tasks) through prepare + shards."""
    for e in range(episodes):
        kind = EMBODIMENTS[e % 2]
        raw_fps = 30.0 if kind == "human" else 20.0
        slowdown = prepare.human_slowdown if kind == "human" else 1.0
        raw_n = int(np.ceil((frames - 1) / (slowdown * prepare.fps) * raw_fps)) + 1
        sid = f"{kind}-{e:03d}"
        ingest, retarget = write_session(
            work / "ingest",
            work / "retarget",
            sid,
            kind=kind,
            task=f"task_{e % 4}",
            width=RAW_WIDTH,
            height=RAW_HEIGHT,
            trajectory=default_trajectory(raw_n, raw_fps, seed=e),
            image_fn=textured_image,
            jpeg_quality=90,
        )
        run_prepare(ingest, retarget, work / "prepared" / sid, prepare)
    run_shards([work / "prepared"], work / "shards", ShardsConfig())
    return work / "shards"


def train_preset(
    name: str,
    config: TrainConfig,
    shards: Path,
    loader: LoaderConfig,
    prepare: PrepareConfig,
    work: Path,
) -> dict[str, Any]:
    log(f"train {name}: {config.steps} steps at batch {config.batch_size}")
    start = time.perf_counter()
    result = train(
        shards, work / name, config, loader, prepare.transform(), work / f"{name}.state", progress=False
    )
    assert result is not None
    figures = {
        "encoder": config.policy.encoder,
        "image_size": config.policy.image_size,
        "batch_size": config.batch_size,
        "steps": config.steps,
        "num_workers": config.num_workers,
        "torch_threads": config.threads or (1 if config.deterministic else torch.get_num_threads()),
        "samples_per_s": round(result.samples_per_s, 1),
        "data_wait_share": round(result.data_wait_share, 4),
        "wall_s": round(time.perf_counter() - start, 1),
    }
    log(f"  {figures['samples_per_s']} samples/s, data wait {100 * result.data_wait_share:.1f}%")
    return figures


def observation(dataset: ShardDataset, sample: int, task: str) -> Observation:
    """A run-time observation for ``sample``: its proprio history, a raw HD720 camera frame."""
    row = int(dataset.sample_rows[sample])
    hist = np.clip(
        row + dataset.config.chunking.history_offsets(), int(dataset.sample_episode_start[sample]), None
    )
    frame = textured_image(sample, CAMERA_WIDTH, CAMERA_HEIGHT)[..., ::-1]  # BGR -> RGB
    return Observation(
        image=np.ascontiguousarray(frame),
        wrist_poses=dataset.T[hist],
        hand_joints=dataset.hand[hist],
        task=task,
        embodiment=EMBODIMENTS[int(dataset.sample_embodiment[sample])],
    )


def _busy_jiffies() -> tuple[int, int]:
    """(machine-wide busy CPU ticks, this process's CPU ticks) so far (Linux /proc)."""
    fields = [int(x) for x in Path("/proc/stat").read_text().split("\n", 1)[0].split()[1:]]
    busy = sum(fields) - fields[3] - fields[4]  # all but idle and iowait
    own = Path("/proc/self/stat").read_text().rsplit(")", 1)[1].split()
    return busy, int(own[11]) + int(own[12])


def act_latency(
    model_dir: Path, dataset: ShardDataset, threads: int, warmup: int, calls: int
) -> dict[str, Any]:
    """``other_load_cores``: CPU cores' worth of other processes' work during the timed calls (a
    shared machine; with a core taken, a 2-thread OpenMP region waits on its descheduled thread)."""
    with torch_threads(threads):
        policy = Policy.from_checkpoint(model_dir)
        task = policy.transform.tasks[0]
        obs = [observation(dataset, int(s), task) for s in np.linspace(0, len(dataset) - 1, 8).astype(int)]
        for i in range(warmup):
            policy.act(obs[i % len(obs)])
        times = []
        busy0, own0, wall0 = *_busy_jiffies(), time.perf_counter()
        for i in range(calls):
            start = time.perf_counter()
            policy.act(obs[i % len(obs)])
            times.append(time.perf_counter() - start)
        busy1, own1 = _busy_jiffies()
        other = (busy1 - busy0 - (own1 - own0)) / os.sysconf("SC_CLK_TCK") / (time.perf_counter() - wall0)
        # the image half alone (crop/resize + JPEG round trip), for where the time goes
        start = time.perf_counter()
        for i in range(calls):
            policy.inputs(obs[i % len(obs)])
        inputs_ms = (time.perf_counter() - start) / calls * 1e3
    ms = np.asarray(times) * 1e3
    return {
        "torch_threads": threads,
        "inference_steps": policy.model.config.inference_steps,
        "frame": [CAMERA_HEIGHT, CAMERA_WIDTH, 3],
        "calls": calls,
        "warmup": warmup,
        "p50_ms": round(float(np.percentile(ms, 50)), 2),
        "p95_ms": round(float(np.percentile(ms, 95)), 2),
        "mean_ms": round(float(ms.mean()), 2),
        "inputs_mean_ms": round(inputs_ms, 2),
        "other_load_cores": round(max(0.0, other), 2),
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--dataset", type=Path, default=None, help="shards to train on (default: synthetic)")
    parser.add_argument("--params", type=Path, default=PARAMS, help="presets: policy/train/loader/prepare")
    parser.add_argument("--episodes", type=int, default=8, help="synthetic episodes")
    parser.add_argument("--frames", type=int, default=60, help="policy steps per synthetic episode")
    parser.add_argument("--steps", type=int, default=30, help="training steps per preset")
    parser.add_argument("--batch", type=int, default=32)
    parser.add_argument("--workers", type=int, default=None, help="loader threads (default: the preset's)")
    parser.add_argument(
        "--threads", type=int, default=None, help="torch threads in training (default: preset)"
    )
    parser.add_argument("--dinov2-steps", type=int, default=5)
    parser.add_argument("--dinov2-image-size", type=int, default=224)
    parser.add_argument(
        "--act-threads",
        default="2,1",
        help="torch thread counts for act, comma-separated (first: the goal's)",
    )
    parser.add_argument("--act-warmup", type=int, default=5)
    parser.add_argument("--act-calls", type=int, default=50)
    args = parser.parse_args(argv)

    base = load_params(args.params, "train", TrainConfig, shared=("policy",))
    loader = load_params(args.params, "loader", LoaderConfig, shared=("chunking",))
    prepare = load_params(args.params, "prepare", PrepareConfig)
    overrides: dict[str, Any] = {"batch_size": args.batch, "checkpoint_every": 10**9}
    if args.workers is not None:
        overrides["num_workers"] = args.workers
    if args.threads is not None:
        overrides["threads"] = args.threads
    base = replace(base, **overrides)

    with tempfile.TemporaryDirectory(prefix="bench-train-") as tmp:
        work = Path(tmp)
        start = time.perf_counter()
        shards = args.dataset or build_shards(work / "data", args.episodes, args.frames, prepare)
        build_s = time.perf_counter() - start
        dataset = ShardDataset(shards, loader)
        log(f"dataset {shards}: {len(dataset)} samples, images {dataset.image_shape} ({build_s:.1f} s)")

        presets: dict[str, Any] = {
            "small_cnn": train_preset(
                "small_cnn", replace(base, steps=args.steps), shards, loader, prepare, work
            )
        }
        if importlib.util.find_spec("transformers") is None:
            presets["dinov2_small"] = {"skipped": "transformers not installed"}
            log("dinov2_small: skipped (transformers not installed)")
        else:
            dinov2 = replace(
                base,
                steps=args.dinov2_steps,
                policy=replace(base.policy, encoder="dinov2_small", image_size=args.dinov2_image_size),
            )
            presets["dinov2_small"] = train_preset("dinov2_small", dinov2, shards, loader, prepare, work)

        act: dict[str, Any] = {}
        for threads in [int(t) for t in args.act_threads.split(",")]:
            log(f"act: {args.act_calls} calls at {threads} thread(s)")
            figures = act_latency(work / "small_cnn", dataset, threads, args.act_warmup, args.act_calls)
            log(f"  p50 {figures['p50_ms']} ms, p95 {figures['p95_ms']} ms")
            act[f"threads_{threads}"] = figures
        headline = next(iter(act.values()))
        result = {
            "dataset": str(args.dataset) if args.dataset else "synthetic",
            "samples": len(dataset),
            "shard_image": list(dataset.image_shape),
            "cpu_count": os.cpu_count(),
            "loadavg_1min": round(os.getloadavg()[0], 2),
            "torch_version": torch.__version__,
            # with another job on one of 2 cores, OpenMP's default active wait makes 2-thread act
            # calls wait on a descheduled thread (seconds); PASSIVE trades that for a smaller cost
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY", "default"),
            "train": presets,
            "act": act,
            "goals": {
                "data_wait_share_below": 0.10,
                "act_p95_ms_below": 100.0,
                "data_wait_met": all(
                    p.get("data_wait_share", 1.0) < 0.10 for p in presets.values() if "skipped" not in p
                ),
                "act_threads": headline["torch_threads"],
                "act_p95_met": headline["p95_ms"] < 100.0,
            },
        }
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
