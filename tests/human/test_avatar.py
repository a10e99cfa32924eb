"""The MuJoCo hand avatar: compiles, steps cleanly and renders exactly the given skeleton."""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from motiontrans.human.avatar import BONE_BODY_NAMES, HandAvatar, attach_hand_avatar, hand_avatar_mjcf
from motiontrans.human.hand import BONES, hand_forward, preset


def _warnings(data) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}


def _pose(seed: int, side="right"):
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = (0.1, -0.2, 0.5)
    return hand_forward(np.random.default_rng(seed).uniform(-0.1, 1.4, 20), T, side=side)


def test_avatar_model_steps_one_second_without_warnings():
    model = mujoco.MjModel.from_xml_string(hand_avatar_mjcf())
    data = mujoco.MjData(model)
    avatar = HandAvatar(model)
    for i in range(round(1.0 / model.opt.timestep)):
        if i % 50 == 0:
            avatar.apply(data, hand_forward(preset("fist" if (i // 50) % 2 else "open")))
        mujoco.mj_step(model, data)
    assert _warnings(data) == {}
    assert model.nmocap == 2 + len(BONES)


def test_capsules_span_exactly_the_bones():
    model = mujoco.MjModel.from_xml_string(hand_avatar_mjcf(side="left"))
    data = mujoco.MjData(model)
    avatar = HandAvatar(model)
    pose = _pose(3, side="left")
    avatar.apply(data, pose)
    mujoco.mj_kinematics(model, data)
    for name, (a, b) in zip(BONE_BODY_NAMES, BONES, strict=True):
        g = model.geom("avatar_" + name)
        centre = data.geom(g.id).xpos
        axis = data.geom(g.id).xmat.reshape(3, 3)[:, 2]
        half = model.geom_size[g.id, 1]
        ends = sorted(
            [centre - half * axis, centre + half * axis], key=lambda p: np.linalg.norm(p - pose.positions[a])
        )
        np.testing.assert_allclose(ends[0], pose.positions[a], atol=1e-9)
        np.testing.assert_allclose(ends[1], pose.positions[b], atol=1e-9)
    # The wrist body carries the wrist joint's pose; the forearm runs along its +Z.
    np.testing.assert_allclose(data.body("avatar_wrist").xpos, pose.positions[1], atol=1e-12)
    np.testing.assert_allclose(data.body("avatar_wrist").xmat.reshape(3, 3), pose.rotations()[1], atol=1e-9)


def test_positions_only_input_and_attach_into_a_scene():
    spec = mujoco.MjSpec.from_string(
        '<mujoco><worldbody><geom type="plane" size="1 1 0.1"/></worldbody></mujoco>'
    )
    attach_hand_avatar(spec, prefix="human_", collide=False)
    model = spec.compile()
    data = mujoco.MjData(model)
    assert model.nmocap == 2 + len(BONES)
    avatar = HandAvatar(model, prefix="human_")
    pose = _pose(4)
    avatar.apply(data, pose.positions)  # no orientations: wrist orientation from the palm
    mujoco.mj_forward(model, data)
    np.testing.assert_allclose(data.body("human_wrist").xpos, pose.positions[1], atol=1e-12)
    avatar_geoms = [i for i in range(model.ngeom) if model.geom(i).name.startswith("human_")]
    assert len(avatar_geoms) == 2 + len(BONES)
    assert not model.geom_contype[avatar_geoms].any() and not model.geom_conaffinity[avatar_geoms].any()
    assert data.ncon == 0
