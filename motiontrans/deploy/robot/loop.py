"""The robot-side control loop: a :class:`RobotInterface` driven at 20 Hz from a :class:`PolicyLink`
through the :class:`~motiontrans.deploy.robot.executor.ChunkExecutor` and the safety box
(:mod:`motiontrans.contract.safety`).

Per control tick ``n``: wait for the tick's time on the injected clock (ticks that went by while
the loop was blocked are skipped, never replayed), observe, take in any answered plan, send a new
observation when one is due and no request is in flight, then command the executor's set-point
for the next tick (clamped; the speed limit counts from the measured start), or hold the last safe
command when there is none (the watchdog; reported as a ``hold`` event when it starts and
``resume`` when it ends). The safety box bounds the orientation around the pose measured at the
episode's reset.

Planners (registry :data:`PLANNERS`): ``sync`` calls the policy inline (simulation on virtual time:
the world waits for the model, so results do not depend on inference speed); ``thread`` runs the
request in a worker thread while the loop keeps its 20 Hz (a real robot; latency compensation then
drops the steps that went by).
"""

from __future__ import annotations

import math
import queue
import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from motiontrans.contract.safety import SafetyBox, SafetyConfig
from motiontrans.contract.types import Observation, RobotCommand, RobotFrame
from motiontrans.deploy.robot.client import Plan, PolicyLink
from motiontrans.deploy.robot.executor import ANCHORS, ChunkExecutor, ExecutorConfig, command_from_state
from motiontrans.deploy.robot.robot import Clock, RobotInterface
from motiontrans.errors import MotionTransError
from motiontrans.registry import Registry


@dataclass(frozen=True)
class PlanRequest:
    obs: Observation
    obs_step: int
    tick: int


@dataclass(frozen=True)
class PlanResult:
    request: PlanRequest
    plan: Plan | None
    error: str = ""


class Planner(Protocol):
    def busy(self) -> bool: ...

    def submit(self, request: PlanRequest) -> None: ...

    def poll(self) -> PlanResult | None: ...

    def close(self) -> None: ...


def _ask(policy: PolicyLink, request: PlanRequest) -> PlanResult:
    try:
        return PlanResult(request, policy.infer(request.obs))
    except (MotionTransError, OSError, ValueError) as exc:  # server error reply, lost connection
        return PlanResult(request, None, f"{type(exc).__name__}: {exc}")


class SyncPlanner:
    def __init__(self, policy: PolicyLink) -> None:
        self.policy = policy
        self._done: PlanResult | None = None

    def busy(self) -> bool:
        return False

    def submit(self, request: PlanRequest) -> None:
        self._done = _ask(self.policy, request)

    def poll(self) -> PlanResult | None:
        done, self._done = self._done, None
        return done

    def close(self) -> None:
        pass


class ThreadedPlanner:
    """One request at a time in a worker thread; ``poll`` never blocks."""

    def __init__(self, policy: PolicyLink) -> None:
        self.policy = policy
        self._requests: queue.Queue[PlanRequest | None] = queue.Queue()
        self._results: queue.Queue[PlanResult] = queue.Queue()
        self._in_flight = False
        self._thread = threading.Thread(target=self._work, name="planner", daemon=True)
        self._thread.start()

    def _work(self) -> None:
        while (request := self._requests.get()) is not None:
            self._results.put(_ask(self.policy, request))

    def busy(self) -> bool:
        return self._in_flight

    def submit(self, request: PlanRequest) -> None:
        if self._in_flight:
            raise RuntimeError("a request is already in flight")
        self._in_flight = True
        self._requests.put(request)

    def poll(self) -> PlanResult | None:
        try:
            result = self._results.get_nowait()
        except queue.Empty:
            return None
        self._in_flight = False
        return result

    def wait(self, timeout: float | None = None) -> PlanResult | None:
        """Block until the request in flight is answered (tests, shutdown)."""
        try:
            result = self._results.get(timeout=timeout)
        except queue.Empty:
            return None
        self._in_flight = False
        return result

    def close(self) -> None:
        self._requests.put(None)
        self._thread.join()


PLANNERS: Registry[Callable[[PolicyLink], Planner]] = Registry("planner")
PLANNERS.add("sync", SyncPlanner)
PLANNERS.add("thread", ThreadedPlanner)


@dataclass(frozen=True)
class LoopConfig:
    executor: ExecutorConfig = field(default_factory=ExecutorConfig)
    safety: SafetyConfig = field(default_factory=SafetyConfig)
    planner: str = "sync"  # PLANNERS: sync | thread

    def __post_init__(self) -> None:
        PLANNERS.get(self.planner)
        if self.safety.control_hz != self.executor.control_hz:
            raise ValueError("safety.control_hz must equal executor.control_hz")


@dataclass(frozen=True)
class LoopEvent:
    tick: int
    kind: str  # plan | hold | resume | clamp | policy_error
    detail: dict[str, Any] = field(default_factory=dict)


@dataclass
class EpisodeLog:
    ticks: list[int] = field(default_factory=list)
    commands: list[RobotCommand] = field(default_factory=list)
    events: list[LoopEvent] = field(default_factory=list)
    hold_ticks: int = 0

    def of_kind(self, kind: str) -> list[LoopEvent]:
        return [e for e in self.events if e.kind == kind]


class TickSink(Protocol):
    """Sees every commanded tick (the rollout recorder)."""

    wants_images: bool

    def on_tick(self, tick: int, frame: RobotFrame, command: RobotCommand) -> None: ...


class ControlLoop:
    def __init__(
        self,
        robot: RobotInterface,
        policy: PolicyLink,
        clock: Clock,
        config: LoopConfig | None = None,
    ) -> None:
        self.robot = robot
        self.policy = policy
        self.clock = clock
        self.config = config or LoopConfig()
        self.safety = SafetyBox(self.config.safety)
        obs_spec = policy.metadata["observation"]
        self.proprio_horizon = int(obs_spec["wrist_poses"]["shape"][0])
        self.image_history = int(obs_spec["image"]["history"])

    def _clock_tick(self, t0: float) -> int:
        # The tick whose time has come (a hair of tolerance for float sums of the tick period).
        return math.floor((self.clock.now() - t0) * self.config.executor.control_hz + 1e-6)

    def run(
        self,
        task: str,
        seed: int,
        ticks: int,
        *,
        should_stop: Callable[[int, RobotFrame], bool] | None = None,
        sink: TickSink | None = None,
        policy_seed: int | None = None,
    ) -> EpisodeLog:
        """One episode of at most ``ticks`` control ticks (``should_stop`` may end it earlier);
        ``sink`` sees every commanded tick (the rollout recorder). ``seed`` starts the robot's
        episode (the sim's arrangement) and, unless ``policy_seed`` is given, the policy's noise."""
        cfg = self.config.executor
        anchor = ANCHORS.get(cfg.anchor)
        dt = 1.0 / cfg.control_hz
        executor = ChunkExecutor(cfg, self.policy.action_spec)
        log = EpisodeLog()
        frames: deque[RobotFrame] = deque(maxlen=max(self.proprio_horizon, self.image_history))
        planner = PLANNERS.get(self.config.planner)(self.policy)
        # The safety box's orientation bound is around the episode's start (the demos' start).
        start_pose = np.asarray(self.robot.reset(task, seed).wrist_pose, dtype=np.float64).copy()
        self.policy.reset(seed if policy_seed is None else policy_seed)
        last_safe: RobotCommand | None = None
        holding = False
        t0 = self.clock.now()
        n = 0
        try:
            while n < ticks:
                self.clock.sleep_until(t0 + n * dt)
                n = max(n, self._clock_tick(t0))
                if n >= ticks:
                    break
                boundary = n % executor.r == 0
                frame = self.robot.observe(image=self._image_wanted(boundary, executor, n, sink))
                if boundary:
                    frames.append(anchor(frame, log.commands[-1] if log.commands else None))
                self._collect(planner.poll(), executor, log, t0)
                if boundary and executor.plan_due(n) and not planner.busy():
                    if frame.image is None:  # a plan made due by the chunk just collected
                        frame = self.robot.observe(image=True)
                        frames[-1] = anchor(frame, log.commands[-1] if log.commands else None)
                    request = PlanRequest(
                        self._observation(frames, task),
                        executor.observed(n, frame.wrist_pose, frame.hand_joints),
                        n,
                    )
                    planner.submit(request)
                    self._collect(planner.poll(), executor, log, t0)
                    n = max(n, self._clock_tick(t0))  # a blocking request took time
                    if n >= ticks:
                        break
                # The set-point of the next tick: a command sent now is reached over this control
                # period (a position servo, the sim's one physics tick), so the robot is at the
                # chunk's pose for step k at step k, as in the data (a set-point of this tick would
                # lag one tick, and re-anchoring on the measured pose would lose it every plan).
                target = executor.target(n + 1)
                if target is None:
                    base = last_safe or RobotCommand(frame.wrist_pose, frame.hand_joints)
                    command = RobotCommand(base.wrist_pose, base.hand_joints, hold=True)
                    if not holding:
                        log.events.append(LoopEvent(n, "hold", {"step": (n + 1) // executor.r}))
                    holding = True
                    log.hold_ticks += 1
                else:
                    if holding:
                        log.events.append(LoopEvent(n, "resume", {}))
                    holding = False
                    # Before the first command the measured pose is the reference: the speed
                    # limit holds from the first tick, and a non-finite first command holds still.
                    reference = last_safe or RobotCommand(frame.wrist_pose, frame.hand_joints)
                    clamped = self.safety.clamp(
                        command_from_state(target), frame.T_base_camera, reference, start_pose
                    )
                    command = clamped.command
                    if clamped.reasons:
                        log.events.append(LoopEvent(n, "clamp", {"reasons": list(clamped.reasons)}))
                    if not command.hold:
                        last_safe = command
                self.robot.command(command)
                log.ticks.append(n)
                log.commands.append(command)
                if sink is not None:
                    sink.on_tick(n, frame, command)
                if should_stop is not None and should_stop(n, frame):
                    break
                n += 1
        finally:
            planner.close()
        return log

    def _image_wanted(
        self, boundary: bool, executor: ChunkExecutor, tick: int, sink: TickSink | None
    ) -> bool:
        """Whether this tick's observation needs a camera frame: at a step boundary where a plan is
        due (with one image of history the policy looks at no other), at every boundary with a longer
        history, and wherever the sink records images. A frame costs a render (in simulation the
        largest share of a rollout after the policy) or a camera read."""
        if sink is not None and sink.wants_images:
            return True
        if not boundary:
            return False
        return self.image_history > 1 or executor.plan_due(tick)

    def _observation(self, frames: deque[RobotFrame], task: str) -> Observation:
        # The proprio history at policy steps, oldest first; at the episode start the first frame
        # repeats (as the loader clips a window at the episode's first step).
        seq = list(frames)
        history = [seq[0]] * (self.proprio_horizon - len(seq)) + seq[-self.proprio_horizon :]
        shown = [seq[0]] * (self.image_history - len(seq)) + seq[-self.image_history :]
        images = [f.image for f in shown if f.image is not None]
        if len(images) != len(shown):
            raise ValueError("an observation needs camera frames at policy steps")
        image = images[-1] if self.image_history == 1 else np.stack(images)
        return Observation(
            image=np.asarray(image, dtype=np.uint8),
            wrist_poses=np.stack([f.wrist_pose for f in history]),
            hand_joints=np.stack([f.hand_joints for f in history]),
            task=task,
            embodiment="robot",
        )

    def _collect(
        self, result: PlanResult | None, executor: ChunkExecutor, log: EpisodeLog, t0: float
    ) -> None:
        if result is None:
            return
        arrival = max(result.request.tick, self._clock_tick(t0))
        if result.plan is None:
            executor.replan_now()
            log.events.append(LoopEvent(arrival, "policy_error", {"error": result.error}))
            return
        dropped = executor.add(result.plan.chunk.states, result.request.obs_step, arrival)
        detail = {"obs_step": result.request.obs_step, "dropped": dropped, **result.plan.timing}
        log.events.append(LoopEvent(arrival, "plan", detail))
