"""Scenes: the registry, every scene compiles and steps cleanly, headless rendering works."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from motiontrans.robots.mjcf import set_robot_home
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.recorders import robot_camera_pose
from motiontrans.sim.render import EgoRenderer
from motiontrans.sim.scenes import DEFAULT_SCENE, SCENES
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.world import Placement, World

SMALL = CameraIntrinsics.zed2_like(160, 90)


def _warnings(data) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}


def test_scene_registry() -> None:
    assert len(SCENES) >= 4
    assert DEFAULT_SCENE == "green_table" and "green_table" in SCENES
    assert len({SCENES.get(n).table_rgb1 for n in SCENES}) == len(SCENES)  # scenes look different


@pytest.mark.parametrize("scene", SCENES.names())
def test_every_scene_compiles_and_steps_one_second_without_warnings(scene: str) -> None:
    task = TASKS.get("bread_pad")
    world = World(SCENES.get(scene), task.props, "robot", SMALL)
    placements = {
        "bread": Placement(0.5, -0.1, 1.6),
        "red_pad": Placement(0.5, 0.15),
        "distractor0": Placement(0.8, 0.35),
        "distractor1": Placement(0.3, 0.4),
    }
    world.reset(placements)
    set_robot_home(world.model, world.data)
    for _ in range(round(1.0 / world.model.opt.timestep)):
        mujoco.mj_step(world.model, world.data)
    assert _warnings(world.data) == {}
    # props rest where they were put
    np.testing.assert_allclose(world.prop_pose("bread")[:3, 3], (0.5, -0.1, 0.0), atol=2e-3)


def test_human_world_compiles_with_the_avatar() -> None:
    world = World(SCENES.get(DEFAULT_SCENE), TASKS.get("bread_bucket").props, "human", SMALL)
    world.reset({"bread": Placement(0.45, -0.1), "green_bucket": Placement(0.55, 0.15)})
    assert len(world.hand_geoms) >= 21  # palm, forearm and 19 bones
    assert world.touching() == set()


def test_headless_rendering_gives_the_configured_size_and_a_real_image() -> None:
    world = World(SCENES.get(DEFAULT_SCENE), TASKS.get("bread_pad").props, "robot", SMALL)
    world.reset({"bread": Placement(0.5, -0.1, 1.6), "red_pad": Placement(0.5, 0.15)})
    set_robot_home(world.model, world.data)
    world.set_camera_pose(robot_camera_pose(np.random.default_rng(0)))
    world.forward()
    with EgoRenderer(world) as renderer:
        rgb = renderer.rgb()
        jpeg = renderer.jpeg()
    assert rgb.shape == (90, 160, 3) and rgb.dtype == np.uint8
    assert rgb.std() > 10.0  # not a blank frame
    # the green table fills the lower half of the default scene's view
    lower = rgb[60:, :, :].reshape(-1, 3).mean(axis=0)
    assert lower[1] > lower[0] and lower[1] > lower[2]
    assert jpeg[:2] == b"\xff\xd8"
