"""Policy serving latency on loopback: ``serve-policy`` in its own process, a client sending one
640x480 observation per request, the round trip split into transport and inference.

1. ``jpeg``: the camera frame JPEG-compressed by the client (q90, what a robot sends); ``raw``: the
   same frame as a raw uint8 array (0.9 MB a request). For each, p50/p99 of:
   ``round_trip_ms`` (client send -> reply decoded), ``server_ms`` (request received -> reply
   packed, in the server), ``infer_ms`` (``Policy.act``: transforms + DDIM sampling),
   ``decode_ms`` (server: request unpacked + checked + JPEG decoded), ``transport_ms`` =
   round trip - server time (websocket framing, loopback TCP, msgpack of the reply, the client's
   decode), ``client_encode_ms`` (JPEG encode before sending).
2. ``loop``: the 20 Hz control loop on the real clock with the threaded planner, for ``--loop-s``
   seconds against the same server (a static robot with a 640x480 camera): ticks commanded,
   missed and held, plans made, actions dropped by latency compensation, achieved planning period.

The model is a checkpoint folder (``--model``) or, by default, a random-weight checkpoint of the
small CPU preset (``PolicyConfig()`` defaults, 224x224 shard images, 16 DDIM steps) built on a few
synthetic sessions. The server runs with ``--threads`` torch threads (default 1). The last line
printed is one JSON object with every figure.

    .venv/bin/python bench/serve.py [--model DIR] [--requests 200] [--loop-s 10] [--threads 1]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path
from typing import Any

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from motiontrans.contract.types import (  # noqa: E402
    Observation,
    RobotCommand,
    RobotFrame,
)
from motiontrans.dataset.loader import LoaderConfig, ShardDataset  # noqa: E402
from motiontrans.dataset.prepare import PrepareConfig, prepare_session, write_prepared  # noqa: E402
from motiontrans.dataset.shards import ShardsConfig, build_shards  # noqa: E402
from motiontrans.deploy.robot.client import RemotePolicy  # noqa: E402
from motiontrans.deploy.robot.loop import ControlLoop, LoopConfig  # noqa: E402
from motiontrans.deploy.robot.robot import MonotonicClock  # noqa: E402
from motiontrans.io import atomic_dir  # noqa: E402
from motiontrans.policy.checkpoint import write_policy_files  # noqa: E402
from motiontrans.policy.config import PolicyConfig  # noqa: E402
from motiontrans.policy.policy import build_model, policy_metadata  # noqa: E402
from motiontrans.testing.dataset import textured_image, write_session  # noqa: E402

WIDTH, HEIGHT = 640, 480


def random_checkpoint(work: Path) -> Path:
    """The small CPU preset with random weights (latency does not depend on the weights)."""
    import torch

    prepare = PrepareConfig()
    prepared = []
    for i, (kind, task) in enumerate((("human", "pick_cup"), ("robot", "place_box"))):
        ingest, retarget = write_session(
            work / "ingest", work / "retarget", f"{kind}-{i}", kind=kind, task=task, n_frames=30,
            width=320, height=240, image_fn=textured_image, seed=i,
        )  # fmt: skip
        out = work / "prepared" / f"{kind}-{i}"
        write_prepared(prepare_session(ingest, retarget, prepare), out)
        prepared.append(out)
    build_shards(prepared, work / "shards", ShardsConfig())
    dataset = ShardDataset(work / "shards", LoaderConfig())
    config = PolicyConfig()
    torch.manual_seed(0)
    model = build_model(config, dataset.config, len(dataset.tasks["task_name"]))
    meta = policy_metadata(dataset, config, prepare.transform(), pretrained=model.pretrained)
    with atomic_dir(work / "model") as tmp:
        write_policy_files(tmp, model.state_dict(), model.state_dict(), meta)
    return work / "model"


def start_server(model: Path, threads: int) -> tuple[subprocess.Popen[str], str]:
    cmd = [sys.executable, "-m", "commands.cli", "serve-policy", "--model", str(model), "--port", "0",
           "--threads", str(threads)]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True
    )
    assert proc.stdout is not None
    for line in proc.stdout:
        found = re.match(r"listening on (ws://\S+)", line)
        if found:
            # keep draining the pipe so the server never blocks on a full stdout
            threading.Thread(target=lambda: [None for _ in proc.stdout or ()], daemon=True).start()
            return proc, found.group(1)
    raise RuntimeError(f"serve-policy exited with {proc.wait()} before it was ready")


def observation(task: str, rng: np.random.Generator) -> Observation:
    poses = np.tile(np.eye(4), (2, 1, 1))
    poses[:, :3, 3] = [[0.05, 0.1, 0.5], [0.06, 0.1, 0.5]]
    frame = textured_image(int(rng.integers(1000)), WIDTH, HEIGHT)[:, :, ::-1].copy()  # BGR -> RGB
    return Observation(frame, poses, np.full((2, 6), 0.2), task, "robot")


def percentiles(values: list[float]) -> dict[str, float]:
    a = np.asarray(values)
    return {"p50": round(float(np.percentile(a, 50)), 3), "p99": round(float(np.percentile(a, 99)), 3)}


def round_trips(url: str, jpeg: bool, requests: int, warmup: int) -> dict[str, Any]:
    rng = np.random.default_rng(0)
    with RemotePolicy(url, jpeg_quality=90 if jpeg else None) as client:
        task = client.metadata["tasks"][-1]
        obs = [observation(task, rng) for _ in range(8)]
        rows: list[dict[str, float]] = []
        for i in range(warmup + requests):
            plan = client.infer(obs[i % len(obs)])
            if i >= warmup:
                t = plan.timing
                rows.append({**t, "transport_ms": t["round_trip_ms"] - t["server_ms"]})
    keys = ("round_trip_ms", "transport_ms", "server_ms", "infer_ms", "decode_ms", "client_encode_ms")
    return {k: percentiles([r[k] for r in rows]) for k in keys}


class StaticRobot:
    """A robot that is where it was told to be, with a fixed 640x480 camera frame."""

    def __init__(self, clock: MonotonicClock) -> None:
        self.clock = clock
        self.pose = np.eye(4)
        self.pose[:3, 3] = [0.05, 0.1, 0.5]
        self.hand = np.full(6, 0.2)
        self.image = textured_image(0, WIDTH, HEIGHT)[:, :, ::-1].copy()
        # the camera 0.5 m behind the workspace, looking along +x of the base, so poses stay in the box
        self.T_base_camera = np.array([[0, 0, 1, 0.0], [-1, 0, 0, 0.3], [0, -1, 0, 0.3], [0, 0, 0, 1.0]])

    def reset(self, task: str, seed: int) -> RobotFrame:
        return self.observe()

    def observe(self, *, image: bool = True) -> RobotFrame:
        return RobotFrame(
            self.clock.now(), self.image if image else None, self.pose, self.hand, self.T_base_camera
        )

    def command(self, command: RobotCommand) -> None:
        self.pose, self.hand = command.wrist_pose, command.hand_joints


def control_loop(url: str, seconds: float) -> dict[str, Any]:
    clock = MonotonicClock()
    ticks = int(seconds * 20)
    with RemotePolicy(url, jpeg_quality=90) as client:
        task = client.metadata["tasks"][-1]
        loop = ControlLoop(StaticRobot(clock), client, clock, LoopConfig(planner="thread"))
        start = time.monotonic()
        log = loop.run(task, seed=0, ticks=ticks)
        wall = time.monotonic() - start
    plans = log.of_kind("plan")
    plan_ticks = [e.tick for e in plans]
    return {
        "ticks": ticks,
        "ticks_commanded": len(log.ticks),
        "ticks_missed": ticks - len(log.ticks),
        "hold_ticks": log.hold_ticks,
        "plans": len(plans),
        "dropped_actions_max": max((int(e.detail["dropped"]) for e in plans), default=0),
        "plan_period_s": round(float(np.mean(np.diff(plan_ticks))) / 20, 3) if len(plans) > 1 else None,
        "wall_s": round(wall, 3),
        "control_hz": round((len(log.ticks) - 1) / wall, 2),  # tick 0 is at t = 0
    }


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--model", type=Path, default=None)
    parser.add_argument("--requests", type=int, default=200)
    parser.add_argument("--warmup", type=int, default=10)
    parser.add_argument("--loop-s", type=float, default=10.0)
    parser.add_argument("--threads", type=int, default=1)
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="bench-serve-") as tmp:
        model = args.model or random_checkpoint(Path(tmp))
        proc, url = start_server(model, args.threads)
        try:
            result: dict[str, Any] = {
                "model": str(args.model) if args.model else "random small CPU preset (PolicyConfig defaults)",
                "image": f"{WIDTH}x{HEIGHT}",
                "requests": args.requests,
                "server_threads": args.threads,
                "cpu_count": os.cpu_count(),
                "jpeg": round_trips(url, True, args.requests, args.warmup),
                "raw": round_trips(url, False, args.requests, args.warmup),
            }
            if args.loop_s > 0:
                result["loop"] = control_loop(url, args.loop_s)
        finally:
            proc.terminate()
            proc.wait(timeout=60)
    for mode in ("jpeg", "raw"):
        r = result[mode]
        print(
            f"{mode:>4}: round trip p50 {r['round_trip_ms']['p50']:.2f} / "
            f"p99 {r['round_trip_ms']['p99']:.2f} ms; "
            f"transport p50 {r['transport_ms']['p50']:.2f} / p99 {r['transport_ms']['p99']:.2f} ms; "
            f"inference p50 {r['infer_ms']['p50']:.2f} / p99 {r['infer_ms']['p99']:.2f} ms"
        )
    print(json.dumps(result))
    return result


if __name__ == "__main__":
    main()
