"""Generated MJCF/URDF models: they compile, step cleanly, agree with pinocchio and compose."""

from __future__ import annotations

import mujoco
import numpy as np
import pinocchio as pin
import pytest
from scipy.spatial.transform import Rotation

from motiontrans.robots import params as P
from motiontrans.robots.kinematics import full_model
from motiontrans.robots.mjcf import (
    actuator_ids,
    attach_franka_inspire,
    attach_inspire_hand,
    franka_inspire_fragments,
    franka_inspire_mjcf,
    hand_joint_values,
    inspire_hand_mjcf,
    qpos_addresses,
    set_arm_q,
    set_hand_q,
    set_robot_home,
)
from motiontrans.robots.urdf import franka_inspire_urdf, franka_urdf, inspire_hand_urdf

from .conftest import random_arm_q, random_hand_q

SCENE_IN_DEGREES = """<mujoco><worldbody><geom name="floor" type="plane" size="2 2 0.1"/>
<body name="cube" pos="0.6 0 0.1"><freejoint/><geom type="box" size="0.03 0.03 0.03"/></body>
</worldbody></mujoco>"""


def random_pose(seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    T = np.eye(4)
    T[:3, :3] = Rotation.random(random_state=seed).as_matrix()
    T[:3, 3] = rng.uniform(-0.5, 0.5, 3)
    return T


def warnings_of(data: mujoco.MjData) -> dict[str, int]:
    return {mujoco.mjtWarning(i).name: int(w.number) for i, w in enumerate(data.warning) if w.number}


def attached_scene_xml() -> mujoco.MjModel:
    spec = mujoco.MjSpec.from_string(SCENE_IN_DEGREES)
    T_arm = np.eye(4)
    T_arm[:3, 3] = (-0.3, 0.0, 0.0)
    attach_franka_inspire(spec, T_arm, prefix="r_")
    T_hand = np.eye(4)
    T_hand[:3, 3] = (0.5, 0.5, 0.4)
    attach_inspire_hand(spec, T_hand, prefix="h_")
    return spec.compile()


MODELS = {
    "franka_inspire": lambda: mujoco.MjModel.from_xml_string(franka_inspire_mjcf()),
    "franka_inspire_placed": lambda: mujoco.MjModel.from_xml_string(franka_inspire_mjcf(random_pose(1))),
    "inspire_hand_mocap": lambda: mujoco.MjModel.from_xml_string(inspire_hand_mjcf(floating="mocap")),
    "inspire_hand_free": lambda: mujoco.MjModel.from_xml_string(inspire_hand_mjcf(floating="free")),
    "inspire_hand_fixed": lambda: mujoco.MjModel.from_xml_string(
        inspire_hand_mjcf(random_pose(2), floating="fixed")
    ),
    "attached_scene": attached_scene_xml,
}


@pytest.mark.parametrize("name", list(MODELS))
def test_model_steps_one_second_without_warnings(name):
    model = MODELS[name]()
    data = mujoco.MjData(model)
    prefixes = ["r_", "h_"] if name == "attached_scene" else [""]
    for prefix in prefixes:
        if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, prefix + "panda_joint1") >= 0:
            set_robot_home(model, data, prefix)
        set_hand_q(model, data, np.zeros(6), prefix)
    mujoco.mj_forward(model, data)
    steps = round(1.0 / model.opt.timestep)
    for i in range(steps):
        if i == steps // 4:  # close the hand(s) half-way through
            for prefix in prefixes:
                data.ctrl[actuator_ids(model, P.HAND_JOINT_NAMES, prefix)] = (
                    np.array(P.HAND_JOINT_UPPER) * 0.9
                )
        mujoco.mj_step(model, data)
    assert warnings_of(data) == {}
    assert np.all(np.isfinite(data.qpos))
    for prefix in prefixes:
        q = data.qpos[qpos_addresses(model, P.HAND_JOINT_NAMES, prefix)]
        np.testing.assert_allclose(q, np.array(P.HAND_JOINT_UPPER) * 0.9, atol=0.02)


def _sites(model, data, names, prefix=""):
    return np.array([data.site(prefix + n).xpos for n in names])


def test_hand_alone_mujoco_matches_pinocchio(hand_kin):
    rng = np.random.default_rng(0)
    T_base = random_pose(5)
    model = mujoco.MjModel.from_xml_string(inspire_hand_mjcf(T_base, floating="fixed"))
    data = mujoco.MjData(model)
    for q in random_hand_q(rng, 25):
        set_hand_q(model, data, q)
        mujoco.mj_kinematics(model, data)
        expected = hand_kin.fingertip_positions(q) @ T_base[:3, :3].T + T_base[:3, 3]
        np.testing.assert_allclose(_sites(model, data, P.FINGERTIP_FRAMES), expected, atol=1e-6, rtol=0)
        np.testing.assert_allclose(data.site("hand_base").xpos, T_base[:3, 3], atol=1e-12)


def test_floating_hand_sites_follow_the_free_joint(hand_kin):
    model = mujoco.MjModel.from_xml_string(inspire_hand_mjcf(floating="free"))
    data = mujoco.MjData(model)
    q = np.array([0.3, 0.6, 0.9, 1.2, 0.4, 1.0])
    set_hand_q(model, data, q)
    T = random_pose(9)
    x, y, z, w = Rotation.from_matrix(T[:3, :3]).as_quat()
    data.qpos[:7] = [*T[:3, 3], w, x, y, z]
    mujoco.mj_kinematics(model, data)
    expected = hand_kin.fingertip_positions(q) @ T[:3, :3].T + T[:3, 3]
    np.testing.assert_allclose(_sites(model, data, P.FINGERTIP_FRAMES), expected, atol=1e-6, rtol=0)


def test_arm_and_hand_mujoco_matches_pinocchio(robot_kin):
    rng = np.random.default_rng(1)
    model = mujoco.MjModel.from_xml_string(franka_inspire_mjcf())
    data = mujoco.MjData(model)
    for q_arm, q_hand in zip(random_arm_q(rng, 25), random_hand_q(rng, 25), strict=True):
        set_arm_q(model, data, q_arm)
        set_hand_q(model, data, q_hand)
        mujoco.mj_kinematics(model, data)
        np.testing.assert_allclose(
            _sites(model, data, P.FINGERTIP_FRAMES),
            robot_kin.fingertip_positions(q_arm, q_hand),
            atol=1e-6,
            rtol=0,
        )
        flange = robot_kin.arm.flange_pose(q_arm)
        np.testing.assert_allclose(data.site(P.FLANGE_FRAME).xpos, flange[:3, 3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(data.site(P.FLANGE_FRAME).xmat.reshape(3, 3), flange[:3, :3], atol=1e-9)
        base = robot_kin.arm.hand_base_pose(q_arm)
        np.testing.assert_allclose(data.site(P.HAND_BASE_FRAME).xpos, base[:3, 3], atol=1e-6, rtol=0)
        np.testing.assert_allclose(data.site(P.HAND_BASE_FRAME).xmat.reshape(3, 3), base[:3, :3], atol=1e-9)


def test_full_urdf_agrees_with_composed_kinematics(robot_kin):
    model = full_model()
    data = model.createData()
    assert model.nq == model.nv == 13
    rng = np.random.default_rng(2)
    names = P.PANDA_JOINT_NAMES + P.HAND_JOINT_NAMES
    idx = [model.joints[model.getJointId(n)].idx_q for n in names]
    for q_arm, q_hand in zip(random_arm_q(rng, 10), random_hand_q(rng, 10), strict=True):
        q = np.zeros(13)
        q[idx] = np.concatenate([q_arm, q_hand])
        pin.framesForwardKinematics(model, data, q)
        tips = np.array([data.oMf[model.getFrameId(n)].translation for n in P.FINGERTIP_FRAMES])
        np.testing.assert_allclose(tips, robot_kin.fingertip_positions(q_arm, q_hand), atol=1e-12)


def test_mimic_constraints_hold_after_stepping():
    model = mujoco.MjModel.from_xml_string(franka_inspire_mjcf())
    data = mujoco.MjData(model)
    set_robot_home(model, data)
    rng = np.random.default_rng(3)
    hand_act = actuator_ids(model, P.HAND_JOINT_NAMES)
    for target in random_hand_q(rng, 3):
        data.ctrl[hand_act] = target
        for _ in range(250):
            mujoco.mj_step(model, data)
        values = {n: data.joint(n).qpos[0] for n in hand_joint_values(np.zeros(6))}
        primary = [values[n] for n in P.HAND_JOINT_NAMES]
        for name, expected in hand_joint_values(primary).items():
            assert abs(values[name] - expected) < 3e-3, name
        np.testing.assert_allclose(primary, target, atol=0.02)


def test_mjcf_limits_and_names_come_from_params():
    model = mujoco.MjModel.from_xml_string(franka_inspire_mjcf())
    assert model.nu == 13 and model.neq == 6
    for i, name in enumerate(P.PANDA_JOINT_NAMES):
        np.testing.assert_array_equal(
            model.joint(name).range, [P.PANDA_JOINT_LOWER[i], P.PANDA_JOINT_UPPER[i]]
        )
        np.testing.assert_array_equal(model.actuator(name).ctrlrange, model.joint(name).range)
    for i, name in enumerate(P.HAND_JOINT_NAMES):
        np.testing.assert_array_equal(model.joint(name).range, [P.HAND_JOINT_LOWER[i], P.HAND_JOINT_UPPER[i]])
        np.testing.assert_array_equal(model.actuator(name).ctrlrange, model.joint(name).range)
    for site in (*P.FINGERTIP_FRAMES, P.FLANGE_FRAME, P.HAND_BASE_FRAME):
        assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SITE, site) >= 0
    # Robot geoms never collide with each other but do with default scene geoms.
    assert set(model.geom_contype) == {2} and set(model.geom_conaffinity) == {1}
    assert np.all(model.body_gravcomp[1:] == 1.0)


def test_generation_is_deterministic():
    assert franka_inspire_mjcf() == franka_inspire_mjcf()
    assert inspire_hand_urdf() == inspire_hand_urdf()
    assert franka_inspire_urdf() == franka_inspire_urdf()


def test_urdfs_fold_mimics_in_pinocchio():
    hand = pin.buildModelFromXML(inspire_hand_urdf(), mimic=True)
    assert (hand.nq, hand.nv) == (6, 6)
    assert inspire_hand_urdf().count("<mimic ") == 6
    arm = pin.buildModelFromXML(franka_urdf())
    assert arm.nq == 7
    for frame in (P.FLANGE_FRAME, P.HAND_BASE_FRAME):
        assert arm.existFrame(frame)


def test_attach_keeps_radians_prefixes_names_and_places_the_base(arm_kin):
    spec = mujoco.MjSpec.from_string(SCENE_IN_DEGREES)
    T = random_pose(4)
    attach_franka_inspire(spec, T, prefix="r_")
    model = spec.compile()
    data = mujoco.MjData(model)
    np.testing.assert_allclose(model.joint("r_panda_joint1").range, [-2.8973, 2.8973])
    assert model.nu == 13 and model.neq == 6
    assert model.equality("r_mimic_hand_index_intermediate").name
    set_robot_home(model, data, prefix="r_")
    expected = T @ arm_kin.flange_pose(P.PANDA_HOME_Q)
    np.testing.assert_allclose(data.site("r_panda_flange").xpos, expected[:3, 3], atol=1e-9)


def test_string_fragments_paste_into_a_scene(arm_kin):
    T = random_pose(6)
    frag = franka_inspire_fragments(T)
    xml = (
        '<mujoco><compiler angle="radian"/><worldbody><geom type="plane" size="1 1 0.1"/>'
        f"{frag.worldbody}</worldbody><equality>{frag.equality}</equality>"
        f"<actuator>{frag.actuator}</actuator></mujoco>"
    )
    model = mujoco.MjModel.from_xml_string(xml)
    data = mujoco.MjData(model)
    set_robot_home(model, data)
    expected = T @ arm_kin.hand_base_pose(P.PANDA_HOME_Q)
    np.testing.assert_allclose(data.site("hand_base").xpos, expected[:3, 3], atol=1e-9)


def test_mocap_hand_follows_its_target():
    model = mujoco.MjModel.from_xml_string(inspire_hand_mjcf(floating="mocap"))
    data = mujoco.MjData(model)
    set_hand_q(model, data, np.zeros(6))
    mujoco.mj_forward(model, data)
    for _ in range(500):
        data.mocap_pos[0] = (0.05, 0.0, 0.02)
        mujoco.mj_step(model, data)
    np.testing.assert_allclose(data.body("hand_base").xpos, (0.05, 0.0, 0.02), atol=2e-3)


def test_exported_files_load_and_are_byte_identical(tmp_path):
    from motiontrans.model_files import write_model_files

    paths = write_model_files(tmp_path / "a")
    again = write_model_files(tmp_path / "b")
    for name, path in paths.items():
        assert path.read_bytes() == again[name].read_bytes()
        if name.endswith(".xml"):
            mujoco.MjModel.from_xml_path(str(path))
        else:
            pin.buildModelFromUrdf(str(path), mimic=True)
    assert sorted(p.name for p in (tmp_path / "a").iterdir()) == sorted(paths)  # no temp files left
