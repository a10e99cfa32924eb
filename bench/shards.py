"""The ``shards`` aggregate: adding one episode to an existing dataset vs building it again.

Prepares ``--episodes + 1`` small synthetic sessions through the real pipeline (textured 640x360
frames -> 224x224 q90 JPEGs of about 12 KB, ``--frames`` policy steps each, human and robot
alternating over 4 tasks), then times, in ``--rounds`` rounds (best round reported, medians too):

- ``rebuild_s``: ``run_shards`` over all N + 1 episodes into a new folder (what every added
  session cost in format 1, which rewrote the whole image store);
- ``add_one_s``: the same call over a copy of the folder built from the first N (the copy is not
  timed): only the new episode's image array and statistic sums are written;
- ``noop_s``: the same call again over the up-to-date folder.

It also counts the bytes each writes (files new or replaced, by inode) and checks that the
incremental folder is byte-identical to the rebuilt one. The last line printed is one JSON object.

    .venv/bin/python bench/shards.py [--episodes 200] [--frames 30] [--rounds 3]
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
from numpy.typing import NDArray

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

from motiontrans.dataset.prepare import PrepareConfig  # noqa: E402
from motiontrans.dataset.schema import EMBODIMENTS  # noqa: E402
from motiontrans.testing.dataset import default_trajectory, textured_image, write_session  # noqa: E402
from stages.prepare import run_prepare  # noqa: E402
from stages.shards import run_shards  # noqa: E402

RAW_WIDTH, RAW_HEIGHT = 640, 360


def _episode_image(episode: int, frame: int, width: int, height: int) -> NDArray[np.uint8]:
    return textured_image(frame + 1000 * episode, width, height)


def prepare_episodes(work: Path, episodes: int, frames: int) -> list[Path]:
    config = PrepareConfig()
    dirs = []
    for e in range(episodes):
        kind = EMBODIMENTS[e % 2]
        raw_fps = 30.0 if kind == "human" else 20.0
        slowdown = config.human_slowdown if kind == "human" else 1.0
        raw_n = int(np.ceil((frames - 1) / (slowdown * config.fps) * raw_fps)) + 1
        sid = f"{kind}-{e:04d}"
        ingest, retarget = write_session(
            work / "ingest",
            work / "retarget",
            sid,
            kind=kind,
            task=f"task_{e % 4}",
            width=RAW_WIDTH,
            height=RAW_HEIGHT,
            trajectory=default_trajectory(raw_n, raw_fps, seed=e),
            # distinct frames per episode: identical ones would share one content-keyed array
            image_fn=functools.partial(_episode_image, e),
            jpeg_quality=90,
        )
        run_prepare(ingest, retarget, work / "prepared" / sid, config)
        dirs.append(work / "prepared" / sid)
    return dirs


def files_of(root: Path) -> dict[str, tuple[int, int]]:
    """relative path -> (inode, size) of every file."""
    return {
        str(p.relative_to(root)): (p.stat().st_ino, p.stat().st_size)
        for p in sorted(root.rglob("*"))
        if p.is_file()
    }


def written_bytes(before: dict[str, tuple[int, int]], after: dict[str, tuple[int, int]]) -> int:
    return sum(size for rel, (ino, size) in after.items() if before.get(rel, (None, 0))[0] != ino)


def same_bytes(a: Path, b: Path) -> bool:
    fa, fb = files_of(a), files_of(b)
    return fa.keys() == fb.keys() and all((a / k).read_bytes() == (b / k).read_bytes() for k in fa)


def timed(dirs: list[Path], out: Path) -> float:
    start = time.perf_counter()
    run_shards(dirs, out)
    return time.perf_counter() - start


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--episodes", type=int, default=200, help="episodes already in the dataset")
    parser.add_argument("--frames", type=int, default=30, help="policy steps per episode")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-shards-") as tmp:
        work = Path(tmp)
        start = time.perf_counter()
        dirs = prepare_episodes(work, args.episodes + 1, args.frames)
        prepare_s = time.perf_counter() - start
        # the new episode sorts into the middle of the episode order (a human one, task_2)
        new = dirs.pop(len(dirs) // 2 if (len(dirs) // 2) % 2 == 0 else len(dirs) // 2 - 1)
        base = work / "base"
        run_shards(dirs, base)
        rebuild, add, noop = [], [], []
        add_written = rebuild_written = 0
        for r in range(args.rounds):
            fresh = work / f"rebuild-{r}"
            rebuild.append(timed([*dirs, new], fresh))
            rebuild_written = sum(size for _, size in files_of(fresh).values())
            grown = work / f"grown-{r}"
            shutil.copytree(base, grown)
            before = files_of(grown)
            add.append(timed([*dirs, new], grown))
            add_written = written_bytes(before, files_of(grown))
            noop.append(timed([*dirs, new], grown))
            identical = same_bytes(fresh, grown)
            if not identical:
                raise SystemExit(f"round {r}: the incremental folder differs from the rebuilt one")
            shutil.rmtree(fresh)
        info = json.loads((grown / "meta/info.json").read_text())
        figures: dict[str, Any] = {
            "bench": "shards",
            "episodes_before": args.episodes,
            "frames_per_episode": args.frames,
            "frames": info["totals"]["frames"],
            "jpeg_mb": round(info["image_store"]["bytes"] / 1e6, 2),
            "prepare_s": round(prepare_s, 2),
            "rebuild_s": round(min(rebuild), 3),
            "add_one_s": round(min(add), 3),
            "noop_s": round(min(noop), 3),
            "median_s": {
                "rebuild": round(statistics.median(rebuild), 3),
                "add_one": round(statistics.median(add), 3),
                "noop": round(statistics.median(noop), 3),
            },
            "rebuild_over_add_one": round(min(rebuild) / min(add), 1),
            "rebuild_written_mb": round(rebuild_written / 1e6, 2),
            "add_one_written_mb": round(add_written / 1e6, 3),
            "incremental_equals_rebuild": True,
            "rounds": args.rounds,
        }
    print(json.dumps(figures))


if __name__ == "__main__":
    main()
