"""Menagerie-style checks of the simulated world: every scene with every task compiles, steps one
second of physics without MuJoCo warnings or instability (no NaN, bounded energy, nothing flying
off) and renders."""

from __future__ import annotations

import numpy as np
import pytest

from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng
from motiontrans.sim.scenes import SCENES
from motiontrans.sim.tasks import TASKS
from motiontrans.sim.world import World

TINY = CameraIntrinsics.zed2_like(32, 18)
STEPS = round(1.0 / 0.005)  # one simulated second at the world's 5 ms step
# Mechanical energy bound after a second at rest: the arm holding its home posture, props settled
# (a blow-up reaches thousands of joules within a few steps).
MAX_KINETIC_J = 0.5


def _settle_and_render(scene: str, names: list[str]) -> None:
    import mujoco

    from motiontrans.robots import params as RP
    from motiontrans.robots.mjcf import actuator_ids, set_robot_home
    from motiontrans.sim.render import EgoRenderer

    for name in names:
        task = TASKS.get(name)
        world = World(SCENES.get(scene), task.props, task.embodiment, TINY, with_distractors=True)
        m, d = world.model, world.data
        arrangement = task.arrange(task, episode_rng(3, "menagerie", scene, name))
        world.reset(arrangement.placements)
        for joint, value in task.initial_joints.items():
            world.set_joint(joint, value)
        if task.embodiment == "robot":
            set_robot_home(m, d)
            d.ctrl[actuator_ids(m, RP.PANDA_JOINT_NAMES)] = RP.PANDA_HOME_Q
            d.ctrl[actuator_ids(m, RP.HAND_JOINT_NAMES)] = RP.HAND_OPEN_Q
        m.opt.enableflags |= mujoco.mjtEnableBit.mjENBL_ENERGY
        mujoco.mj_step(m, d, STEPS)
        where = f"{scene}/{name}"
        assert np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel)), where
        assert [int(w.number) for w in d.warning] == [0] * len(d.warning), where
        assert d.energy[1] < MAX_KINETIC_J, (where, float(d.energy[1]))
        # nothing left the table's neighbourhood (a blown-up body ends far away)
        assert float(np.abs(d.xpos[1:, :2]).max()) < 25.0 and float(d.xpos[1:, 2].min()) > -1.0, where
        world.forward()
        with EgoRenderer(world) as renderer:
            rgb = renderer.rgb()
        assert rgb.shape == (TINY.height, TINY.width, 3) and rgb.std() > 0.0, where


@pytest.mark.parametrize("scene", list(SCENES))
def test_every_task_in_scene_compiles_steps_and_renders(scene: str) -> None:
    _settle_and_render(scene, list(TASKS))
