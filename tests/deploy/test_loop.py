"""The control loop on virtual time with a fake robot and a fake policy: which ticks plan, which
set-points go out (exactly), what latency, failures and the watchdog do."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from motiontrans.contract.safety import SafetyConfig
from motiontrans.deploy.robot.executor import ExecutorConfig
from motiontrans.deploy.robot.loop import ControlLoop, LoopConfig, PlanRequest, ThreadedPlanner
from motiontrans.deploy.robot.robot import ManualClock
from tests.deploy.conftest import observation
from tests.deploy.fakes import START, FakePolicy, FakeRobot

W = np.exp(-0.1)
# A box far larger than the fake chunks' x values, no speed limit: set-points pass unchanged.
OPEN = SafetyConfig(workspace_min=(-1e6, -1e6, -1e6), workspace_max=(1e6, 1e6, 1e6), max_speed_m_s=None)


def _loop(policy: FakePolicy, clock: ManualClock, **executor: object) -> tuple[ControlLoop, FakeRobot]:
    robot = FakeRobot(clock)
    config = LoopConfig(executor=ExecutorConfig(**executor), safety=OPEN)  # type: ignore[arg-type]
    return ControlLoop(robot, policy, clock, config), robot


def _xs(robot: FakeRobot) -> list[float]:
    return [float(c.wrist_pose[0, 3]) for c in robot.commands]


def test_plans_every_8_steps_and_ensembles_the_overlap() -> None:
    clock = ManualClock()
    policy = FakePolicy(clock)
    loop, robot = _loop(policy, clock)
    log = loop.run("place_box", seed=5, ticks=40)
    assert robot.resets == [("place_box", 5)] and policy.seeds == [5]
    assert [e.tick for e in log.of_kind("plan")] == [0, 16, 32]
    assert log.ticks == list(range(40)) and clock.now() == pytest.approx(39 / 20)
    xs = _xs(robot)
    # chunk 0: x = i at step i + 1; the observed start is the origin of the first interpolation;
    # tick n sends the set-point of tick n + 1 (the robot reaches it over the tick)
    assert xs[:4] == [(START[0] + 0.0) / 2, 0.0, 0.5, 1.0]
    assert xs[15] == 7.0  # step 8: only chunk 0
    assert xs[17] == pytest.approx((8.0 + W * 100.0) / (1 + W), abs=1e-12)  # step 9: chunks 0 and 1
    assert log.hold_ticks == 0
    # proprio history at policy steps: the first observation repeats the start; the second holds
    # steps 7 and 8, observed at ticks 14 and 16 (the perfect-tracking robot reports the set-point
    # of the tick before)
    first, second = policy.observations[:2]
    assert np.array_equal(first.wrist_poses[0], first.wrist_poses[1])
    assert [p[0, 3] for p in second.wrist_poses] == [xs[13], xs[15]]
    assert robot.observed[:3] == [True, True, False]  # reset, tick 0, tick 1 (no image off-step)
    # a camera frame only where the policy looks (one image of history): the reset and the plans
    imaged = [k - 1 for k, image in enumerate(robot.observed) if image][1:]
    assert imaged == [0, 16, 32]


def test_latency_skips_ticks_and_drops_past_actions() -> None:
    clock = ManualClock()
    policy = FakePolicy(clock, latency_s=0.25)  # 5 ticks = 2.5 steps
    loop, robot = _loop(policy, clock)
    log = loop.run("place_box", seed=0, ticks=12)
    plan = log.of_kind("plan")[0]
    assert (plan.tick, plan.detail["obs_step"], plan.detail["dropped"]) == (5, 0, 1)
    assert log.ticks[:3] == [5, 6, 7]  # ticks 1-4 went by during the blocking request
    assert _xs(robot)[:3] == [2.0, 2.5, 3.0]  # tick 5 sends step 3's set-point: action 2


def test_without_compensation_the_late_chunk_runs_late() -> None:
    clock = ManualClock()
    policy = FakePolicy(clock, latency_s=0.25)
    loop, robot = _loop(policy, clock, latency_compensation=False)
    log = loop.run("place_box", seed=0, ticks=12)
    assert log.of_kind("plan")[0].detail["dropped"] == 0
    assert not robot.commands[0].hold  # tick 5 sends step 3's set-point: the chunk's first
    assert _xs(robot)[:3] == [0.0, 0.5, 1.0]  # action 0 (meant for step 1) at step 3


def test_watchdog_holds_the_last_safe_command_when_the_policy_fails() -> None:
    clock = ManualClock()
    policy = FakePolicy(clock, fail_from=1)
    loop, robot = _loop(policy, clock)
    log = loop.run("place_box", seed=0, ticks=40)
    errors = log.of_kind("policy_error")
    assert [e.tick for e in errors[:3]] == [16, 18, 20]  # asked again at every step boundary
    assert "the model fell over" in errors[0].detail["error"]
    holds = log.of_kind("hold")
    # tick 32 would send the set-point halfway to step 17, which no chunk covers
    assert [e.tick for e in holds] == [32] and holds[0].detail == {"step": 16}
    assert log.hold_ticks == 40 - 32
    last_safe = robot.commands[31]
    assert float(last_safe.wrist_pose[0, 3]) == 15.0 and not last_safe.hold
    for held in robot.commands[32:]:
        assert held.hold and np.array_equal(held.wrist_pose, last_safe.wrist_pose)


def test_commands_are_clamped_in_the_loop() -> None:
    clock = ManualClock()
    policy = FakePolicy(clock)
    robot = FakeRobot(clock)
    loop = ControlLoop(robot, policy, clock, LoopConfig(safety=SafetyConfig(max_speed_m_s=None)))
    log = loop.run("place_box", seed=0, ticks=6)
    assert {r for e in log.of_kind("clamp") for r in e.detail["reasons"]} == {"workspace"}
    assert all(0.15 <= float(c.wrist_pose[0, 3]) <= 0.80 for c in robot.commands)


def test_threaded_planner_never_blocks_the_loop() -> None:
    gate = threading.Event()

    class Blocking(FakePolicy):
        def infer(self, obs):  # type: ignore[no-untyped-def]
            gate.wait()
            return super().infer(obs)

    policy = Blocking()
    planner = ThreadedPlanner(policy)
    try:
        planner.submit(PlanRequest(observation(), 0, 0))
        assert planner.busy() and planner.poll() is None
        with pytest.raises(RuntimeError, match="in flight"):
            planner.submit(PlanRequest(observation(), 1, 2))
        gate.set()
        result = planner.wait(timeout=60)
        assert result is not None and result.plan is not None and not planner.busy()
        assert float(result.plan.chunk.states[0, 0]) == 0.0
    finally:
        gate.set()
        planner.close()


def test_loop_config_maps_from_a_params_section() -> None:
    from motiontrans.config import from_mapping
    from motiontrans.errors import ConfigError

    section = {
        "planner": "thread",
        "executor": {"ensemble": False, "execute_steps": 4},
        "safety": {
            "workspace_min": [0.1, -0.2, 0.0],
            "workspace_max": [0.9, 0.9, 0.7],
            "max_speed_m_s": None,
        },
    }
    config = from_mapping(LoopConfig, section, "deploy")
    assert config.planner == "thread" and config.executor.execute_steps == 4 and not config.executor.ensemble
    assert config.safety.workspace_min == (0.1, -0.2, 0.0) and config.safety.max_speed_m_s is None
    with pytest.raises(ConfigError, match="unknown planner 'fast'"):
        from_mapping(LoopConfig, {"planner": "fast"}, "deploy")


class _StuckRobot(FakeRobot):
    """Never moves: every observation is the start pose (a servo pressed against a surface)."""

    def observe(self, *, image: bool = True):  # type: ignore[no-untyped-def]
        commands, self.commands = self.commands, []
        try:
            return super().observe(image=image)
        finally:
            self.commands = commands


@pytest.mark.parametrize("anchor", ["measured", "commanded"])
def test_the_anchor_is_what_the_proprio_reads(anchor: str) -> None:
    clock = ManualClock()
    policy = FakePolicy(clock)
    robot = _StuckRobot(clock)
    config = LoopConfig(executor=ExecutorConfig(anchor=anchor), safety=OPEN)
    ControlLoop(robot, policy, clock, config).run("place_box", seed=0, ticks=17)
    xs = _xs(robot)
    second = policy.observations[1]  # at tick 16: steps 7 and 8, observed at ticks 14 and 16
    got = [float(p[0, 3]) for p in second.wrist_poses]
    # measured: where the robot is; commanded: the set-points of the ticks before (13 and 15)
    assert got == ([START[0], START[0]] if anchor == "measured" else [xs[13], xs[15]])
    assert xs[13] == 6.0 and xs[15] == 7.0
    first = policy.observations[0]  # before any command, both read the measured start
    assert [float(p[0, 3]) for p in first.wrist_poses] == [START[0], START[0]]


def test_an_unknown_anchor_is_a_config_error() -> None:
    from motiontrans.errors import ConfigError

    with pytest.raises(ConfigError, match="unknown anchor 'guessed'"):
        ExecutorConfig(anchor="guessed")
