"""One rollout: a policy drives ``MotionTrans-v0`` through the deployment's control loop
(``motiontrans.deploy.robot.loop.ControlLoop``: chunk executor, safety box, watchdog) on virtual time,
with the sync planner, until success or the time limit (or, with the env's ``on_unreachable: stop``,
an unreachable command); the task's rubric scores the trace; the trace also gives the rollout's
release height (``metrics.release_height``). The outcome counts the ticks the safety box changed
the command (``clamps``) and those the env clamped an unreachable command (``unreachable_ticks``).

The sim robot is one :class:`~motiontrans.deploy.robot.RobotInterface`
(:class:`~motiontrans.evaluate.sim_robot.SimRobot`), so what runs here is what runs on the lab's
robot, except the clock (virtual: the world waits for the model, so a result does not depend on
inference speed) and the planner (inline).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from motiontrans.deploy.robot.loop import ControlLoop, EpisodeLog, LoopConfig
from motiontrans.deploy.robot.robot import ManualClock
from motiontrans.errors import MotionTransError
from motiontrans.evaluate.metrics import RolloutOutcome, release_height
from motiontrans.evaluate.policies import EvaluationPolicy
from motiontrans.evaluate.sim_robot import RolloutSink, SimRobot, UnreachableStartError
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.progress import ProgressReport, score

FAILURE_UNREACHABLE_START = "unreachable_start"
# The env's time limit ends every episode (SimRobot.should_stop); the loop's own bound never does.
_NO_TICK_LIMIT = 2**31


class PolicyFailedError(MotionTransError):
    """A policy request failed during a sim rollout (on a real robot the watchdog would hold; in
    the evaluation it is a fault, never a score)."""


@dataclass(frozen=True)
class RolloutResult:
    outcome: RolloutOutcome
    steps: int
    plans: int
    wall_s: float
    seconds: Mapping[str, float] = field(default_factory=dict)  # render, physics, ik, trace, policy
    log: EpisodeLog | None = None  # the loop's commands and events (None: the start was unreachable)


def sim_loop_config(config: LoopConfig) -> LoopConfig:
    """The loop as the sim evaluation runs it: inline planning (``sync``)."""
    if config.planner != "sync":
        raise MotionTransError(f"the sim evaluation plans inline (planner sync), not {config.planner!r}")
    return config


def run_rollout(
    env: MotionTransEnv,
    policy: EvaluationPolicy,
    config: LoopConfig,
    index: int,
    *,
    policy_seed: int = 0,
    options: dict[str, Any] | None = None,
    sink: RolloutSink | None = None,
    label: str = "",
    robot: SimRobot | None = None,
) -> RolloutResult:
    """Roll ``policy`` out on evaluation arrangement ``index`` (``options``: see ``env.draw``).
    ``robot``: the env's :class:`SimRobot` (one is made when not given)."""
    started = time.perf_counter()
    task = env.task
    robot = robot if robot is not None else SimRobot(env)
    robot.prepare(options, sink)
    link = policy.link(robot)
    loop = ControlLoop(robot, link, ManualClock(), sim_loop_config(config))
    try:
        log = loop.run(
            task.name, index, _NO_TICK_LIMIT, should_stop=robot.should_stop, policy_seed=policy_seed
        )
    except UnreachableStartError as exc:
        nothing = score(task.rubric, {}, False)
        extra = {"detail": str(exc), **({"label": label} if label else {})}
        outcome = RolloutOutcome(
            task.name, index, nothing, FAILURE_UNREACHABLE_START, extra, clamps=0, unreachable_ticks=0
        )
        return RolloutResult(outcome, 0, 0, time.perf_counter() - started)
    finally:
        env.skip_render = False
    errors = log.of_kind("policy_error")
    if errors:
        raise PolicyFailedError(f"{task.name} #{index}: {errors[0].detail.get('error', '')}")
    final: ProgressReport = robot.info["report"]
    outcome = RolloutOutcome(
        task.name,
        index,
        final,
        robot.info["failure"],
        {"label": label} if label else {},
        release_height_m=release_height(task, env.trace),
        clamps=len(log.of_kind("clamp")),  # one event a tick at most
        unreachable_ticks=env.unreachable_ticks,
    )
    plans = log.of_kind("plan")
    policy_s = sum(float(e.detail.get("round_trip_ms", 0.0)) for e in plans) / 1e3
    seconds = {**env.seconds, "policy": policy_s}
    if sink is not None:
        sink.end(env, outcome)
    return RolloutResult(outcome, len(env.ticks) - 1, len(plans), time.perf_counter() - started, seconds, log)
