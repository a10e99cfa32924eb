"""The DAG at scale: full build, adding one session and no-op ``dvc status`` / ``dvc repro`` at
N = 10 ... 3,213 small sessions, each against the same work run as plain processes; and a
full-resolution (1280x720) build projected to the paper's million frames.

For each N a throw-away git + DVC repo (``motiontrans.testing.dagrepo``: the project's ``dvc.yaml``
without ``synth`` and the model half) gets one rendered calibration session and N small synthetic
sessions (``motiontrans.testing.raw``: N/2 human sharing the calibration, N/2 robot; 64x48 JPEGs,
12 frames), indexed into buckets of ``--bucket-size`` (``motiontrans index``: the per-session
stages run one process per bucket, ``motiontrans.pipelines``). Then, timed:

- ``own_full_s``: every stage's command (each bucket's calibrate/ingest/retarget/prepare, then the
  aggregates shards/report/dataset_view) run as a plain process, one after another, as DVC would;
- ``dvc_full_s``: ``dvc repro`` of the same repo from nothing recorded (DVC reruns every stage;
  the outputs are checked to equal the plain run's); goal ``dvc_full_s / own_full_s <= 1.25``;
- ``status_noop_s`` / ``repro_noop_s``: ``dvc status`` and ``dvc repro`` with nothing to do (best of
  ``--repeats``; each repro checked to run no stage); goal under 10 s at N = 3,213;
- ``add_one``: write one more human session, ``motiontrans index`` (it gets a new bucket), then its
  bucket's three commands + the aggregates as plain processes (``own_s``), then ``dvc repro``
  (``repro_s``; checked to run exactly that bucket's stages + the aggregates); goal
  ``repro_s / own_s <= 2``, flat in N.

``--fullres N_SESSIONS`` (default 0: off) builds that many 1280x720 sessions (``--fullres-frames``
each) with ``dvc repro`` and reports frames/s per core, the projection to 3,213 sessions and
1,000,000 frames, and the decode-bound floor measured in the same run (``cv2.imdecode`` of the same
720p JPEGs on one core); goal within 1.5x of the floor.

The machine is shared (2 cores), so every figure is wall time of one run (or the best of a few);
compare ratios. The last line printed is one JSON object with every figure.

    .venv/bin/python bench/dag.py [--sizes 10,100,1000,3213] [--bucket-size 64] [--repeats 2]
        [--fullres 100 --fullres-frames 30] [--workdir DIR] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("PYOPENGL_PLATFORM", os.environ["MUJOCO_GL"])
os.environ.setdefault("DVC_NO_ANALYTICS", "1")

import yaml  # noqa: E402

from motiontrans.buckets import DEFAULT_BUCKET_SIZE, PIPELINES_DIR  # noqa: E402
from motiontrans.testing import dagrepo  # noqa: E402
from motiontrans.testing import raw as synthetic_raw  # noqa: E402

CALIBRATION_ID = "calib-0001"
N_FRAMES = 12
SEED = 7


def log(message: str) -> None:
    print(message, file=sys.stderr, flush=True)


def timed(fn: Callable[[], Any]) -> tuple[float, Any]:
    start = time.perf_counter()
    value = fn()
    return time.perf_counter() - start, value


def session_ids(n: int) -> tuple[list[str], list[str]]:
    humans = [f"human-{i:05d}" for i in range(n // 2)]
    robots = [f"robot-{i:05d}" for i in range(n - n // 2)]
    return humans, robots


def write_sessions(raw: Path, calibration: Path, n: int) -> None:
    shutil.copy2(calibration, raw / calibration.name)
    humans, robots = session_ids(n)
    for i, sid in enumerate(humans):
        synthetic_raw.write_human_session(
            raw / f"{sid}.mcap", sid, CALIBRATION_ID, n_frames=N_FRAMES, seed=SEED + i
        )
    for i, sid in enumerate(robots):
        synthetic_raw.write_robot_session(raw / f"{sid}.mcap", sid, n_frames=N_FRAMES, seed=SEED + i)


def stage_commands(repo: Path) -> list[tuple[str, str]]:
    """(address, command) of every stage in the order ``dvc repro`` runs them: the buckets in
    order (each calibrate, ingest, retarget, prepare), then the aggregates."""
    out: list[tuple[str, str]] = []
    calibrations = []
    for pipeline in sorted((repo / PIPELINES_DIR).glob("*/dvc.yaml")):
        stages = yaml.safe_load(pipeline.read_text())["stages"]
        rel = pipeline.relative_to(repo).as_posix()
        if "calibrate" in stages:  # every calibration before any retargeting that may need it
            calibrations.append((f"{rel}:calibrate", " ".join(stages["calibrate"]["cmd"].split())))
        out += [(f"{rel}:{n}", " ".join(stages[n]["cmd"].split())) for n in stages if n != "calibrate"]
    document = yaml.safe_load((repo / "dvc.yaml").read_text())
    aggregates = [
        (n, " ".join(document["stages"][n]["cmd"].split())) for n in dagrepo.aggregate_stages(document)
    ]
    return [*calibrations, *out, *aggregates]


def run_plain(repo: Path, commands: list[tuple[str, str]]) -> dict[str, float]:
    """Wall time of each command run as a plain process in ``repo`` (each must succeed)."""
    return {address: command(repo, "bash", "-c", cmd) for address, cmd in commands}


def command(repo: Path, *args: str) -> float:
    """Wall time of one command run in ``repo`` (it must succeed)."""
    seconds, _ = timed(lambda: dagrepo.run(repo, *args))
    return seconds


def outputs_digest(repo: Path) -> dict[str, str]:
    return {
        f"{root}/{k}": v
        for root in ("data/prepared", "data/dataset")
        for k, v in dagrepo.tree_digest(repo / root).items()
        if not k.endswith(".gitignore")  # DVC's own entries for the outputs it tracks
    }


def index(repo: Path, bucket_size: int) -> float:
    return command(
        repo,
        "motiontrans",
        "index",
        "data/raw",
        "--out",
        dagrepo.INDEX_FILE,
        "--bucket-size",
        str(bucket_size),
    )


def make_repo(path: Path, cache_type: str | None) -> Path:
    """A DAG repo; ``cache_type``: DVC's ``cache.type`` (e.g. ``hardlink``), None for DVC's default."""
    repo = dagrepo.create_repo(path)
    if cache_type:
        dagrepo.dvc(repo, "config", "cache.type", cache_type)
        dagrepo.commit(repo, f"cache.type {cache_type}")
    return repo


def measure(
    n: int,
    workdir: Path,
    calibration: Path,
    repeats: int,
    bucket_size: int,
    out: dict[str, Any],
    cache_type: str | None = None,
) -> None:
    """Fill ``out`` with the figures at N = ``n`` (as far as it gets, if something fails)."""
    log(f"--- N = {n}")
    out.update(sessions=n, human=n // 2, robot=n - n // 2, bucket_size=bucket_size)
    out["cache_type"] = cache_type or "default"
    repo = make_repo(workdir / f"n{n}", cache_type)
    raw = repo / dagrepo.RAW_DIR
    out["write_raw_s"], _ = timed(lambda: write_sessions(raw, calibration, n))
    out["index_s"] = index(repo, bucket_size)
    commands = stage_commands(repo)
    out["stages"] = len(commands)
    out["buckets"] = len(list((repo / PIPELINES_DIR).iterdir()))
    log(f"{n} sessions in {out['buckets']} buckets: {out['stages']} stages")

    dagrepo.commit(repo, f"{n} sessions indexed")  # before any output exists (git must not hold them)
    plain = run_plain(repo, commands)
    out["own_full_s"] = sum(plain.values())
    out["own_full_aggregates_s"] = sum(v for k, v in plain.items() if ":" not in k)
    reference = outputs_digest(repo)
    log(f"own work (plain processes) {out['own_full_s']:.1f} s")
    out["dvc_full_s"], result = timed(lambda: dagrepo.repro(repo))
    if len(result.stages_run) != len(commands):
        raise RuntimeError(f"full dvc repro ran {len(result.stages_run)} stages, expected {len(commands)}")
    if outputs_digest(repo) != reference:
        raise RuntimeError("dvc repro wrote other outputs than the plain processes")
    out["full_build_over_own"] = out["dvc_full_s"] / out["own_full_s"]
    dagrepo.commit(repo, "full build")
    log(f"dvc repro full build {out['dvc_full_s']:.1f} s ({out['full_build_over_own']:.2f}x own work)")

    status_times, repro_times = [], []
    for _ in range(repeats):
        status_times.append(command(repo, "dvc", "status"))
        seconds, result = timed(lambda: dagrepo.repro(repo))
        if result.stages_run:
            raise RuntimeError(f"no-op dvc repro ran {result.stages_run}")
        repro_times.append(seconds)
    out["status_noop_s"] = min(status_times)
    out["repro_noop_s"] = min(repro_times)
    out["status_noop_runs_s"], out["repro_noop_runs_s"] = status_times, repro_times
    log(f"no-op status {out['status_noop_s']:.2f} s, repro {out['repro_noop_s']:.2f} s")

    new_id = f"human-{n // 2:05d}"
    synthetic_raw.write_human_session(
        raw / f"{new_id}.mcap", new_id, CALIBRATION_ID, n_frames=N_FRAMES, seed=SEED + n
    )
    add_index = index(repo, bucket_size)
    added = [(a, c) for a, c in stage_commands(repo) if a not in plain]
    aggregates = [(a, c) for a, c in commands if ":" not in a]
    own = run_plain(repo, [*added, *aggregates])
    own_s = sum(own.values())
    add_repro, result = timed(lambda: dagrepo.repro(repo))
    expected = [a for a, _ in (*added, *aggregates)]
    if sorted(result.stages_run) != sorted(expected):
        raise RuntimeError(f"add-one ran {result.stages_run}, expected {expected}")
    out["add_one"] = {
        "index_s": add_index,
        "own_s": own_s,
        "own_session_s": sum(own[a] for a, _ in added),
        "own_aggregates_s": sum(own[a] for a, _ in aggregates),
        "repro_s": add_repro,
        "stages_run": list(result.stages_run),
        "repro_over_own": add_repro / own_s,
    }
    log(f"add-one: index {add_index:.2f} s, own {own_s:.2f} s, repro {add_repro:.2f} s")


def measure_fullres(
    n: int, frames: int, workdir: Path, calibration: Path, bucket_size: int, out: dict[str, Any]
) -> None:
    """A 1280x720 build by ``dvc repro``, frames/s per core, and the decode floor beside it."""
    import cv2

    log(f"--- full resolution: {n} sessions x {frames} frames at 1280x720")
    repo = dagrepo.create_repo(workdir / "fullres")
    raw = repo / dagrepo.RAW_DIR
    shutil.copy2(calibration, raw / calibration.name)
    humans, robots = session_ids(n)
    size = (1280, 720)
    for i, sid in enumerate(humans):
        synthetic_raw.write_human_session(
            raw / f"{sid}.mcap", sid, CALIBRATION_ID, n_frames=frames, seed=SEED + i, size=size
        )
    for i, sid in enumerate(robots):
        synthetic_raw.write_robot_session(raw / f"{sid}.mcap", sid, n_frames=frames, seed=SEED + i, size=size)
    index(repo, bucket_size)
    dagrepo.commit(repo, "fullres sessions")
    seconds, result = timed(lambda: dagrepo.repro(repo))
    total_frames = n * frames
    # The build runs one stage at a time on one core (DVC runs stages in sequence).
    per_core = total_frames / seconds
    from mcap.reader import make_reader

    jpegs: list[bytes] = []
    with open(raw / f"{robots[0]}.mcap", "rb") as handle:
        for _, _channel, message in make_reader(handle).iter_messages():
            if len(message.data) > 10_000 and len(jpegs) < 50:
                jpegs.append(message.data)
    floor = decode_rate(jpegs, cv2)
    frames_paper = 1_000_000
    out.update(
        sessions=n,
        frames=total_frames,
        stages_run=len(result.stages_run),
        build_s=seconds,
        frames_per_s_per_core=per_core,
        decode_floor_frames_per_s=floor,
        over_floor=floor / per_core,
        projected_paper_core_hours=frames_paper / per_core / 3600,
        floor_paper_core_hours=frames_paper / floor / 3600,
    )
    log(f"fullres: {per_core:.1f} frames/s per core, decode floor {floor:.1f}/s ({floor / per_core:.2f}x)")


def decode_rate(messages: list[bytes], cv2: Any) -> float:
    """720p JPEG decodes per second on this core (messages: raw MCAP payloads holding one JPEG)."""
    import numpy as np

    blobs = []
    for data in messages:
        start = data.find(b"\xff\xd8")
        if start >= 0:
            blobs.append(np.frombuffer(data[start:], np.uint8))
    if not blobs:
        raise RuntimeError("no JPEG found in the full-resolution session")
    cv2.setNumThreads(1)
    count, started = 0, time.perf_counter()
    while time.perf_counter() - started < 3.0:
        for blob in blobs:
            if cv2.imdecode(blob, cv2.IMREAD_COLOR) is None:
                raise RuntimeError("a JPEG of the session does not decode")
            count += 1
    return count / (time.perf_counter() - started)


def main(argv: list[str] | None = None) -> dict[str, Any]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--sizes", default="10,100,1000,3213", help="comma-separated session counts")
    parser.add_argument("--bucket-size", type=int, default=DEFAULT_BUCKET_SIZE, help="sessions per bucket")
    parser.add_argument("--cache-type", default=None, help="DVC cache.type for the repos (default: DVC's)")
    parser.add_argument("--fullres", type=int, default=0, help="1280x720 sessions to build (0: skip)")
    parser.add_argument("--fullres-frames", type=int, default=30, help="frames per 1280x720 session")
    parser.add_argument("--repeats", type=int, default=2, help="no-op status/repro runs (best taken)")
    parser.add_argument("--workdir", type=Path, default=None, help="where the repos go (default: a temp dir)")
    parser.add_argument("--keep", action="store_true", help="keep the repos")
    args = parser.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s.strip()]
    workdir = Path(args.workdir or tempfile.mkdtemp(prefix="bench-dag-"))
    workdir.mkdir(parents=True, exist_ok=True)
    dvc_version = dagrepo.run(workdir, "dvc", "--version").stdout.strip()
    result: dict[str, Any] = {
        "bench": "dag",
        "machine": {"cpus": os.cpu_count(), "python": platform.python_version(), "dvc": dvc_version},
        "frames_per_session": N_FRAMES,
        "image_size": list(synthetic_raw.DEFAULT_SIZE),
        "sizes": {},
    }
    started = time.perf_counter()
    try:
        calibration = workdir / f"{CALIBRATION_ID}.mcap"
        result["calibration_render_s"], _ = timed(
            lambda: synthetic_raw.write_calibration_session(calibration, CALIBRATION_ID, seed=SEED)
        )
        for n in sizes:
            try:
                result["sizes"][str(n)] = {}
                measure(
                    n,
                    workdir,
                    calibration,
                    args.repeats,
                    args.bucket_size,
                    result["sizes"][str(n)],
                    args.cache_type,
                )
            except (RuntimeError, subprocess.SubprocessError, OSError) as exc:
                # Record how far this size got and go on: the JSON still says what was reached.
                result.setdefault("errors", {})[str(n)] = str(exc)[-4000:]
                log(f"N = {n} failed: {str(exc)[-2000:]}")
            finally:
                if not args.keep:
                    shutil.rmtree(workdir / f"n{n}", ignore_errors=True)
                    shutil.rmtree(workdir / f"scratch-n{n}", ignore_errors=True)
        if args.fullres:
            try:
                result["fullres"] = {}
                measure_fullres(
                    args.fullres,
                    args.fullres_frames,
                    workdir,
                    calibration,
                    args.bucket_size,
                    result["fullres"],
                )
            except (RuntimeError, subprocess.SubprocessError, OSError) as exc:
                result.setdefault("errors", {})["fullres"] = str(exc)[-4000:]
                log(f"fullres failed: {str(exc)[-2000:]}")
    finally:
        result["total_s"] = time.perf_counter() - started
        if not args.keep and args.workdir is None:
            shutil.rmtree(workdir, ignore_errors=True)
    summary = {
        n: {
            "stages": r["stages"],
            "own_full_s": round(r["own_full_s"], 2),
            "dvc_full_s": round(r["dvc_full_s"], 2),
            "full_build_over_own": round(r["full_build_over_own"], 3),
            "status_noop_s": round(r["status_noop_s"], 3),
            "repro_noop_s": round(r["repro_noop_s"], 3),
            "add_one_own_s": round(r["add_one"]["own_s"], 3),
            "add_one_repro_s": round(r["add_one"]["repro_s"], 3),
            "add_one_over_own": round(r["add_one"]["repro_over_own"], 3),
        }
        for n, r in result["sizes"].items()
        if "add_one" in r
    }
    result["summary"] = summary
    print(json.dumps(result, sort_keys=True))
    return result


if __name__ == "__main__":
    try:
        main()
    except subprocess.TimeoutExpired as exc:  # pragma: no cover
        sys.exit(f"timed out: {exc}")
