"""Benchmark of the simulated collection world: rendering rate and seconds per recorded episode.

    .venv/bin/python bench/synth.py [--small 320x180] [--frames 60] [--cloth-only]

Measures, at 1280x720 and at a small size: egocentric frames rendered per second (render only and
render + JPEG encode, robot world with clutter), and wall seconds per recorded robot and human
episode (physics or kinematics + rendering + JPEG + MCAP writing; human sessions without their
calibration session). Also the cost of one recorded frame (a 20 Hz tick of physics, or the
kinematic human world's forward pass, plus a 224x224 render) of the cloth tasks beside the rigid
``bread_pad`` (``cloth_224``; the goal is at most 3x). Prints a few readable lines, then ONE JSON
object on the last line.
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

import numpy as np


def _size(text: str) -> tuple[int, int]:
    w, h = text.lower().split("x")
    return int(w), int(h)


def render_rate(width: int, height: int, frames: int) -> dict[str, float]:
    from motiontrans.robots.mjcf import set_robot_home
    from motiontrans.sim.camera import CameraIntrinsics
    from motiontrans.sim.recorders import robot_camera_pose
    from motiontrans.sim.render import EgoRenderer, encode_jpeg
    from motiontrans.sim.scenes import SCENES
    from motiontrans.sim.tasks import TASKS
    from motiontrans.sim.world import Placement, World

    task = TASKS.get("bread_pad")
    world = World(SCENES.get("green_table"), task.props, "robot", CameraIntrinsics.zed2_like(width, height))
    world.reset(
        {
            "bread": Placement(0.5, -0.1, 1.6),
            "red_pad": Placement(0.5, 0.15),
            "distractor0": Placement(0.8, 0.35),
            "distractor1": Placement(0.3, 0.4),
        }
    )
    set_robot_home(world.model, world.data)
    world.set_camera_pose(robot_camera_pose(np.random.default_rng(0)))
    world.forward()
    with EgoRenderer(world) as renderer:
        renderer.rgb()  # warm-up
        t0 = time.perf_counter()
        for _ in range(frames):
            rgb = renderer.rgb()
        t_render = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(frames):
            encode_jpeg(renderer.rgb())
        t_both = time.perf_counter() - t0
    del rgb
    return {"render_fps": frames / t_render, "render_jpeg_fps": frames / t_both}


def episode_seconds(width: int, height: int, kind: str) -> dict[str, float]:
    from motiontrans.sim.camera import CameraIntrinsics
    from motiontrans.sim.episode import episode_rng
    from motiontrans.sim.headset import sample_mount
    from motiontrans.sim.recorders import record_human_session, record_robot_session
    from motiontrans.sim.render import EgoRenderer
    from motiontrans.sim.robot_demo import RobotRig
    from motiontrans.sim.scenes import SCENES
    from motiontrans.sim.tasks import TASKS
    from motiontrans.sim.world import World

    name = "bread_pad" if kind == "robot" else "bread_bucket"
    task = TASKS.get(name)
    t0 = time.perf_counter()
    world = World(
        SCENES.get("green_table"), task.props, task.embodiment, CameraIntrinsics.zed2_like(width, height)
    )
    renderer = EgoRenderer(world)
    setup = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bench.mcap"
        t0 = time.perf_counter()
        if kind == "robot":
            summary = record_robot_session(
                path,
                world=world,
                rig=RobotRig(world),
                renderer=renderer,
                task=task,
                rng=episode_rng(0, name, 0),
                session_id="bench-r",
            )
        else:
            summary = record_human_session(
                path,
                world=world,
                renderer=renderer,
                task=task,
                rng=episode_rng(0, name, 0),
                session_id="bench-h",
                calibration_session_id="bench-c",
                T_headset_camera=sample_mount(np.random.default_rng(0)),
            )
        seconds = time.perf_counter() - t0
        size_mb = path.stat().st_size / 1e6
    renderer.close()
    return {
        "seconds_per_episode": seconds,
        "frames": summary.frames,
        "episode_s": summary.duration_s,
        "setup_s": setup,
        "file_mb": size_mb,
    }


CLOTH_TASKS = ("towel_rl_bowl", "wipe_towel", "fold_towel")
RIGID_TASK = "bread_pad"


def frame_cost(name: str, frames: int, size: int = 224) -> dict[str, float]:
    """Milliseconds per recorded frame in a task's world: physics (robot: one 20 Hz tick of
    ``mj_step``; human: ``mj_forward``, the kinematic executor's per-frame work) and render."""
    import mujoco

    from motiontrans.robots.mjcf import set_robot_home
    from motiontrans.sim.camera import CameraIntrinsics
    from motiontrans.sim.episode import episode_rng
    from motiontrans.sim.recorders import robot_camera_pose
    from motiontrans.sim.render import EgoRenderer
    from motiontrans.sim.robot_demo import SUBSTEPS
    from motiontrans.sim.scenes import SCENES
    from motiontrans.sim.tasks import TASKS
    from motiontrans.sim.world import World

    task = TASKS.get(name)
    world = World(
        SCENES.get("green_table"), task.props, task.embodiment, CameraIntrinsics.zed2_like(size, size)
    )
    world.reset(task.arrange(task, episode_rng(0, "bench", name)).placements)
    m, d = world.model, world.data
    if task.embodiment == "robot":
        set_robot_home(m, d)
    world.set_camera_pose(robot_camera_pose(np.random.default_rng(0)))
    world.forward()

    def physics() -> None:
        if task.embodiment == "robot":
            mujoco.mj_step(m, d, SUBSTEPS)
        else:
            mujoco.mj_forward(m, d)

    with EgoRenderer(world) as renderer:
        physics()
        renderer.rgb()  # warm-up
        t0 = time.perf_counter()
        for _ in range(frames):
            physics()
        t_physics = time.perf_counter() - t0
        t0 = time.perf_counter()
        for _ in range(frames):
            physics()
            renderer.rgb()
        t_frame = time.perf_counter() - t0
    return {"physics_ms": 1e3 * t_physics / frames, "frame_ms": 1e3 * t_frame / frames}


def cloth_costs(frames: int) -> dict[str, object]:
    rigid = frame_cost(RIGID_TASK, frames)
    out: dict[str, object] = {RIGID_TASK: {k: round(v, 3) for k, v in rigid.items()}}
    for name in CLOTH_TASKS:
        cost = frame_cost(name, frames)
        out[name] = {
            **{k: round(v, 3) for k, v in cost.items()},
            "frame_vs_rigid": round(cost["frame_ms"] / rigid["frame_ms"], 2),
            "physics_vs_rigid": round(cost["physics_ms"] / rigid["physics_ms"], 2),
        }
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--small", default="320x180", help="the small image size, WxH")
    parser.add_argument("--frames", type=int, default=60, help="frames per render-rate measurement")
    parser.add_argument("--cloth-only", action="store_true", help="only the cloth-vs-rigid frame costs")
    args = parser.parse_args()
    sizes = {"1280x720": (1280, 720), args.small: _size(args.small)}
    out: dict[str, object] = {
        "bench": "synth",
        "host": {
            "cpus": os.cpu_count(),
            "python": platform.python_version(),
            "mujoco_gl": os.environ["MUJOCO_GL"],
        },
    }
    out["cloth_224"] = cloth_costs(max(args.frames, 100))
    print(f"cloth_224: {out['cloth_224']}", flush=True)
    for label, (w, h) in ({} if args.cloth_only else sizes).items():
        rate = render_rate(w, h, args.frames)
        robot = episode_seconds(w, h, "robot")
        human = episode_seconds(w, h, "human")
        out[label] = {
            "render_fps": round(rate["render_fps"], 1),
            "render_jpeg_fps": round(rate["render_jpeg_fps"], 1),
            "robot_seconds_per_episode": round(robot["seconds_per_episode"], 2),
            "robot_frames": robot["frames"],
            "robot_episode_s": round(robot["episode_s"], 2),
            "robot_file_mb": round(robot["file_mb"], 2),
            "human_seconds_per_episode": round(human["seconds_per_episode"], 2),
            "human_frames": human["frames"],
            "human_episode_s": round(human["episode_s"], 2),
            "human_file_mb": round(human["file_mb"], 2),
            "world_setup_s": round(robot["setup_s"], 2),
        }
        print(f"{label}: {out[label]}", flush=True)
    print(json.dumps(out, sort_keys=True))


if __name__ == "__main__":
    main()
