"""An evaluation run: every (task, arrangement) rolled out in parallel worker processes, then the
outputs of one policy's evaluation folder.

Outputs (``out_dir``):

- ``metrics.json`` — :mod:`motiontrans.evaluate.metrics` (SR and Score per task and the human /
  robot means; per task also the mean release height of the held object and how many rollouts
  released it);
- ``rollouts.parquet`` — one row per rollout (:data:`ROLLOUT_SCHEMA`), the same bytes for equal
  runs; ``release_height_m``: the placement height of a pick-place task's object
  (:func:`motiontrans.evaluate.metrics.release_height`), null when it was never released or the
  task is no pick-place;
- ``timings.parquet`` — the measured times of each rollout (:data:`TIMING_SCHEMA`: wall time and its
  render / physics / IK / policy parts), keyed like ``rollouts.parquet`` by (task, index,
  session_id). Times differ between equal runs, so they live apart from the DVC outputs: this file
  is git-ignored and not a DVC output;
- ``tasks.png`` — SR and Score per task (a DVC image plot);
- ``table.md`` — the per-task table ``make demo`` prints;
- ``rollouts/<session id>.mcap`` — each rollout as a robot session (recording format v1);
- ``contact_sheet.png`` — first / middle / last frame of each rollout.

Rollouts are independent (a worker builds one world per task and reuses it), so the result of a
rollout does not depend on which worker ran it: arrangements come from the evaluation seed set and
the index, the policy's noise from (policy seed, task, index).

Every rollout runs the deployment's control loop (``motiontrans.deploy``: executor, safety box,
watchdog) on the simulated robot. A model is asked in this process (``transport: local``) or
through a policy server (``transport: server``: ``server_url``, or, when that is null, a
``motiontrans serve-policy`` child process on an OS-chosen loopback port for the run); both give
the same rollouts for the same seeds (torch on one thread in each).
"""

from __future__ import annotations

import contextlib
import dataclasses
import logging
import math
import multiprocessing
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import pyarrow as pa

from motiontrans.config import added_field
from motiontrans.contract.safety import SafetyConfig
from motiontrans.deploy.robot.executor import ExecutorConfig
from motiontrans.deploy.robot.loop import LoopConfig
from motiontrans.deploy.serve.process import PolicyServerProcess
from motiontrans.errors import ConfigError
from motiontrans.evaluate.metrics import RolloutOutcome, write_bar_plot, write_metrics
from motiontrans.evaluate.policies import (
    POLICIES,
    TRANSPORTS,
    EvaluationPolicy,
    PolicySpec,
    labels_policy,
    make_policy,
    replay_policy,
)
from motiontrans.evaluate.recording import FrameSampler, RolloutRecorder, Sinks, rollout_session_id
from motiontrans.evaluate.rollout import RolloutResult, run_rollout
from motiontrans.evaluate.sim_robot import SimRobot
from motiontrans.io import write_bytes_atomic
from motiontrans.policy.kernels import torch_runtime, torch_threads

if TYPE_CHECKING:
    from motiontrans.evaluate.labels import LabelDataset, LabelSource
    from motiontrans.evaluate.replay import ReplayData, ReplaySource
from motiontrans.sim.episode import evaluation_rng, seed_text
from motiontrans.sim.robot_demo import ROBOT_HZ
from motiontrans.sim.scenes import DEFAULT_SCENE, SCENES
from motiontrans.sim.tasks import TASKS

log = logging.getLogger(__name__)

# The embedded default: a few human and robot tasks of the synth set (the demo policy knows them).
DEFAULT_TASKS = ("bread_bucket", "banana_plate", "press_stapler", "bread_pad", "press_mouse", "push_cube")
ROLLOUTS_DIR = "rollouts"
# evaluate.scene: each arrangement draws its scene uniformly over SCENES, as synth.scene: mixed
# draws the training data's (motiontrans.sim.synth.MIXED_SCENES): evaluation where it was trained.
MIXED_SCENES = "mixed"


@dataclass(frozen=True)
class EvaluateConfig:
    """Params section ``evaluate``."""

    policy: str = "model"  # a POLICIES name: model | scripted | replay | labels | hold
    tasks: tuple[str, ...] = DEFAULT_TASKS
    arrangements: int = 10  # per task, as in the paper
    seed_set: int = 0  # evaluation seed set (disjoint from every data seed by construction)
    scene: str = DEFAULT_SCENE  # a SCENES name, or mixed: each arrangement draws one (evaluation_scene)
    width: int = 640  # rendered camera frame (the policy's crop scales with it)
    height: int = 360
    time_limit_s: float | None = None  # None: time_limit_factor x the task's longest scripted demo
    time_limit_factor: float = 2.0
    ensemble: bool = False  # temporal ensembling (4 chunks, weights exp(-0.1 i))
    # The pose relative actions start from: measured | commanded. Commanded: the labels oracle on
    # 12 robot episodes (6 tasks x 2) scores SR 1.00 on every task with it, 0.33 with measured (the
    # labels are steps between measured poses; the 20 Hz servo lags its command, so re-anchoring on
    # the measured pose at every plan loses the lag, the pressing depth and the grasp closure).
    anchor: str = "commanded"
    execute_steps: int = 8  # policy steps executed before re-planning (of T_A = 16)
    distractors: bool = True  # the scene's own clutter
    workers: int = 2  # rollout processes (1: in this process)
    record: bool = True  # write each rollout as a recording
    policy_seed: int = 0
    transport: str = "local"  # model: TRANSPORTS: local (in this process) | server (policy server)
    server_url: str | None = None  # transport server: ws://HOST:PORT; None: serve the model for the run
    # A command out of the arm's reach: ON_UNREACHABLE (motiontrans.sim.env): clamp (to the nearest
    # reachable pose, the rollout goes on) | stop (the rollout ends, failure unreachable).
    on_unreachable: str = "clamp"
    # The safety box's orientation limits (SafetyConfig; null: off): turn rate, and the bound around
    # the episode's start orientation (scripted demos of the evaluated tasks: at most 0.83 rad).
    max_rotation_speed_rad_s: float | None = 2.0
    max_rotation_from_reference_rad: float | None = 1.2
    # Where a model's (or scripted, hold) arrangements come from: seed_set (held-out arrangements
    # drawn from ``seed_set``) | recorded (the first ``arrangements`` robot episodes a task of the
    # shard dataset, each in its own recorded scene and arrangement: what the policy trained on).
    # The gap between the two says whether more demonstrations or a better closed loop is needed.
    arrangement_source: Literal["seed_set", "recorded"] = added_field("seed_set")

    def __post_init__(self) -> None:
        if self.policy not in POLICIES:
            raise ConfigError(
                f"evaluate.policy: unknown policy {self.policy!r} (known: {', '.join(POLICIES)})"
            )
        unknown = [t for t in self.tasks if t not in TASKS]
        if unknown:
            raise ConfigError(f"evaluate.tasks: unknown task(s) {', '.join(unknown)}")
        if len(set(self.tasks)) != len(self.tasks) or not self.tasks:
            raise ConfigError("evaluate.tasks: list each task once, at least one")
        if self.scene != MIXED_SCENES and self.scene not in SCENES:
            raise ConfigError(
                f"evaluate.scene: unknown scene {self.scene!r} (known: {', '.join(SCENES)}, {MIXED_SCENES})"
            )
        checks = [
            (self.arrangements >= 1, "arrangements must be >= 1"),
            (self.workers >= 1, "workers must be >= 1"),
            (self.time_limit_s is None or self.time_limit_s > 0, "time_limit_s must be positive"),
            (self.time_limit_factor > 0, "time_limit_factor must be positive"),
        ]
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"evaluate: {message}")
        if self.arrangement_source == "recorded" and self.policy in ("scripted", "replay"):
            raise ConfigError(
                f"evaluate: policy {self.policy} has its own arrangements, not arrangement_source recorded"
            )
        if self.transport not in TRANSPORTS:
            raise ConfigError(
                f"evaluate.transport: unknown transport {self.transport!r} (known: {', '.join(TRANSPORTS)})"
            )
        try:
            self.loop()
        except ValueError as exc:
            raise ConfigError(f"evaluate: {exc}") from None

    def loop(self) -> LoopConfig:
        """The deployment's control loop as the evaluation runs it: the paper's schedule (10 Hz
        model, 20 Hz control, T_A = 16, execute 8), inline planning, the default safety box with
        the evaluation's orientation limits. (``__post_init__`` calls it: it also checks
        ``on_unreachable``, which the env reads.)"""
        from motiontrans.sim.env import ON_UNREACHABLE

        ON_UNREACHABLE.get(self.on_unreachable)  # ConfigError naming the known ones
        executor = ExecutorConfig(
            execute_steps=self.execute_steps, ensemble=self.ensemble, anchor=self.anchor
        )
        safety = SafetyConfig(
            max_rotation_speed_rad_s=self.max_rotation_speed_rad_s,
            max_rotation_from_reference_rad=self.max_rotation_from_reference_rad,
        )
        return LoopConfig(executor=executor, safety=safety, planner="sync")


@dataclass(frozen=True)
class Job:
    task: str
    index: int
    # replay: the human episode; labels: the robot episode (index: its rank in the task)
    source: ReplaySource | LabelSource | None = None

    @property
    def session_id(self) -> str:
        return self.source.session_id if self.source is not None else ""


@dataclass(frozen=True)
class ReplayInputs:
    """Where replay finds the human episodes: the prepare, raw and calibrate stages' outputs."""

    prepared: Path
    raw: Path
    calibration: Path


@dataclass(frozen=True)
class LabelInputs:
    """Where labels finds the robot episodes: the shards stage's dataset and the raw recordings."""

    dataset: Path
    raw: Path


@dataclass(frozen=True)
class JobResult:
    job: Job
    result: RolloutResult
    frames: list[np.ndarray] = field(default_factory=list)


def evaluation_scene(config: EvaluateConfig, task: str, index: int) -> str:
    """The scene of evaluation arrangement ``index`` of ``task``: ``evaluate.scene``, or for
    ``mixed`` one drawn uniformly over SCENES (synth's mixed distribution) from the evaluation seed
    set, the task and the index: a pure function, from seeds disjoint from every data seed."""
    if config.scene != MIXED_SCENES:
        return config.scene
    names = SCENES.names()
    return names[int(evaluation_rng(config.seed_set, task, index, "scene").integers(len(names)))]


def policy_seed(config: EvaluateConfig, job: Job) -> int:
    """The policy's noise seed for one rollout (independent of the worker that runs it)."""
    import hashlib

    text = seed_text("policy", config.policy_seed, job.task, job.index).encode()
    return int.from_bytes(hashlib.sha256(text).digest()[:8], "little") >> 1


@dataclass(frozen=True)
class ReplaySetup:
    """One replay job ready to roll out: its env, policy, reset options, trimmed episode."""

    env: Any
    policy: EvaluationPolicy
    options: dict[str, Any]
    data: ReplayData
    dropped: int  # prepared frames cut before the first reachable one


class RolloutWorker:
    """One process's state: the policy and one simulated robot per (task, scene, clutter)."""

    def __init__(self, config: EvaluateConfig, spec: PolicySpec, out_dir: Path | None) -> None:
        self.config = config
        self.spec = spec
        self.out_dir = out_dir
        # replay and labels build one policy per episode (in run); every other policy is built once
        per_episode = spec.name in ("replay", "labels")
        self.policy: EvaluationPolicy | None = None if per_episode else make_policy(spec)
        self.uses_images = self.policy.uses_images if self.policy is not None else False
        self.envs: dict[tuple[str, str, bool], Any] = {}
        self.robots: dict[int, SimRobot] = {}  # id(env) -> its robot
        self.limits: dict[str, int] = {}
        self.label_sets: dict[Path, LabelDataset] = {}  # labels: each shard folder opened once

    def env(self, task: str, scene: str, distractors: bool | None = None) -> Any:
        """The (cached) world of ``task`` in ``scene``; ``distractors``: with the scene's clutter
        props (None: ``evaluate.distractors``; a recorded episode's clutter needs them)."""
        from motiontrans.sim.env import MotionTransEnv

        c = self.config
        key = (task, scene, c.distractors if distractors is None else distractors)
        if key not in self.envs:
            env = MotionTransEnv(
                task,
                scene,
                width=c.width,
                height=c.height,
                seed_set=c.seed_set,
                time_limit_factor=c.time_limit_factor,
                distractors=key[2],
                render_images=self.uses_images or c.record,
                on_unreachable=c.on_unreachable,
            )
            self.envs[key] = env
            self.robots[id(env)] = SimRobot(env)
        return self.envs[key]

    def limit(self, task: str) -> int:
        """The time limit (control ticks) of the arrangements of ``task``: ``time_limit_s``, else the
        longest scripted demonstration over the evaluated arrangements, each in its own scene."""
        c = self.config
        if task not in self.limits:
            if c.time_limit_s is not None:
                self.limits[task] = math.ceil(c.time_limit_s * ROBOT_HZ)
            else:
                self.limits[task] = max(
                    self.env(task, evaluation_scene(c, task, i)).draw(i).max_steps
                    for i in range(c.arrangements)
                )
        return self.limits[task]

    def label_set(self, root: Path) -> LabelDataset:
        from motiontrans.evaluate.labels import LabelDataset

        if root not in self.label_sets:
            self.label_sets[root] = LabelDataset(root)
        return self.label_sets[root]

    def replay(self, job: Job) -> ReplaySetup:
        """A replay job's scene, policy and reset options (the episode trimmed to its reachable
        start; ``dropped``: the frames cut)."""
        from motiontrans.evaluate.replay import (
            ReplaySource,
            load_replay,
            replay_options,
            trim_to_reachable_start,
        )

        c = self.config
        assert isinstance(job.source, ReplaySource)
        scene = job.source.scene or evaluation_scene(c, job.task, job.index)
        data = load_replay(job.source)
        env = self.env(job.task, scene, bool(data.distractors) or c.distractors)
        data, dropped = trim_to_reachable_start(data, env.reachable)
        policy = replay_policy(dataclasses.replace(self.spec, source=job.source), data)
        return ReplaySetup(env, policy, replay_options(data, c.time_limit_factor), data, dropped)

    def run(self, job: Job) -> JobResult:
        from motiontrans.evaluate.labels import LabelSource

        c = self.config
        policy = self.policy
        options: dict[str, Any] = {}
        label = job.session_id
        if isinstance(job.source, LabelSource):
            from motiontrans.evaluate.labels import labels_options

            data = self.label_set(job.source.dataset).load(job.source)
            env = self.env(job.task, data.scene, bool(data.distractors) or c.distractors)
            if self.policy is None:  # labels: the episode's own chunks; else the run's policy in its scene
                policy = labels_policy(dataclasses.replace(self.spec, labels=job.source), data)
            options = labels_options(data, c.time_limit_factor)
        elif job.source is not None:
            replay = self.replay(job)
            env, policy, options = replay.env, replay.policy, replay.options
            label = f"{job.session_id} (from frame {replay.dropped})" if replay.dropped else job.session_id
        else:
            env = self.env(job.task, evaluation_scene(c, job.task, job.index))
            options["max_steps"] = self.limit(job.task)
        assert policy is not None
        sampler = FrameSampler()
        sinks: list[RolloutRecorder | FrameSampler] = [sampler]
        recorder = None
        if c.record and self.out_dir is not None:
            name = job.session_id or rollout_session_id(job.task, job.index, c.policy)
            name = f"eval-{c.policy}-{name}" if job.session_id else name
            recorder = RolloutRecorder(
                self.out_dir / ROLLOUTS_DIR / f"{name}.mcap", policy=c.policy, seed_set=c.seed_set
            )
            sinks.append(recorder)
        try:
            result = run_rollout(
                env,
                policy,
                c.loop(),
                job.index,
                policy_seed=policy_seed(c, job),
                options=options,
                sink=Sinks(sinks),
                label=label,
                robot=self.robots[id(env)],
            )
        except BaseException:
            if recorder is not None:
                recorder.abort()
            raise
        return JobResult(job, result, sampler.picked)

    def close(self) -> None:
        if self.policy is not None:
            self.policy.close()
        for env in self.envs.values():
            env.close()


_WORKER: RolloutWorker | None = None


# torch on one thread: one core per worker (the pool is the parallelism), and the numbers a policy
# server on one thread (``serve-policy --threads 1``) gives, bit for bit.
EVALUATION_TORCH_THREADS = 1


def _init(config: EvaluateConfig, spec: PolicySpec, out_dir: Path | None) -> None:
    global _WORKER
    torch_runtime(EVALUATION_TORCH_THREADS)  # for the worker process's lifetime
    _WORKER = RolloutWorker(config, spec, out_dir)


def _run(job: Job) -> JobResult:
    assert _WORKER is not None
    return _WORKER.run(job)


def jobs(
    config: EvaluateConfig, replay: ReplayInputs | None = None, labels: LabelInputs | None = None
) -> list[Job]:
    """(task, arrangement) pairs; for replay, one job per human episode of the tasks; for labels,
    one per robot episode of the tasks in the shard dataset."""
    if config.policy == "labels":
        if labels is None:
            raise ConfigError("evaluate: policy labels needs the shard dataset and the raw folder")
        from motiontrans.evaluate.labels import find_label_sources

        return _ranked(find_label_sources(labels.dataset, labels.raw, config.tasks))
    if config.policy != "replay" and config.arrangement_source == "recorded":
        if labels is None:
            raise ConfigError(
                "evaluate: arrangement_source recorded needs the shard dataset and the raw folder"
            )
        from motiontrans.evaluate.labels import find_label_sources

        ranked = _ranked(find_label_sources(labels.dataset, labels.raw, config.tasks))
        return [job for job in ranked if job.index < config.arrangements]
    if config.policy != "replay":
        return [Job(task, i) for task in config.tasks for i in range(config.arrangements)]
    if replay is None:
        raise ConfigError("evaluate: policy replay needs the prepared, raw and calibration folders")
    from motiontrans.evaluate.replay import find_sources

    sources = find_sources(replay.prepared, replay.raw, replay.calibration, config.tasks)
    return _ranked(sorted(sources, key=lambda s: (s.task, s.session_id)))


def _ranked(sources: Sequence[ReplaySource | LabelSource]) -> list[Job]:
    """One job per recorded episode, in the given order; index: its rank in its task."""
    ranks: dict[str, int] = {}
    out = []
    for source in sources:
        out.append(Job(source.task, ranks.setdefault(source.task, 0), source))
        ranks[source.task] += 1
    return out


def run_jobs(
    config: EvaluateConfig, spec: PolicySpec, out_dir: Path | None, todo: list[Job]
) -> Iterator[JobResult]:
    """Every rollout, in (task, index) order whatever the worker count."""
    if config.workers == 1 or len(todo) <= 1:
        with torch_threads(EVALUATION_TORCH_THREADS):
            worker = RolloutWorker(config, spec, out_dir)
            try:
                yield from (worker.run(job) for job in todo)
            finally:
                worker.close()
        return
    # spawn: MuJoCo's GL context and torch's threads do not survive a fork
    context = multiprocessing.get_context("spawn")
    with ProcessPoolExecutor(
        max_workers=min(config.workers, len(todo)),
        mp_context=context,
        initializer=_init,
        initargs=(config, spec, out_dir),
    ) as pool:
        yield from pool.map(_run, todo, chunksize=1)


# ------------------------------------------------------------------------------------------------
# Outputs
# ------------------------------------------------------------------------------------------------
ROLLOUT_SCHEMA = pa.schema(
    [
        ("task", pa.string()),
        ("embodiment", pa.string()),
        ("policy", pa.string()),
        ("seed_set", pa.int64()),
        ("index", pa.int64()),
        ("session_id", pa.string()),
        ("success", pa.bool_()),
        ("score", pa.float64()),
        ("points", pa.int64()),
        (
            "stages",
            pa.list_(
                pa.struct(
                    [
                        ("name", pa.string()),
                        ("points", pa.int64()),
                        ("achieved", pa.bool_()),
                        ("counted", pa.bool_()),
                    ]
                )
            ),
        ),
        ("steps", pa.int64()),
        ("plans", pa.int64()),
        ("failure", pa.string()),
        ("release_height_m", pa.float64()),  # nullable: no release (metrics.release_height)
        ("clamps", pa.int64()),  # ticks the safety box changed the command (any reason)
        ("unreachable_ticks", pa.int64()),  # ticks the env clamped an unreachable command
    ]
)
# Wall-clock seconds of each rollout; measured, so never part of a DVC output (see the docstring).
TIMING_SCHEMA = pa.schema(
    [
        ("task", pa.string()),
        ("index", pa.int64()),
        ("session_id", pa.string()),
        ("wall_s", pa.float64()),
        ("render_s", pa.float64()),
        ("physics_s", pa.float64()),
        ("ik_s", pa.float64()),
        ("policy_s", pa.float64()),
    ]
)
TIMINGS_FILE = "timings.parquet"


def rollout_rows(config: EvaluateConfig, results: Sequence[JobResult]) -> pa.Table:
    rows = []
    for r in results:
        o = r.result.outcome
        rows.append(
            {
                "task": o.task,
                "embodiment": TASKS.get(o.task).embodiment,
                "policy": config.policy,
                "seed_set": config.seed_set,
                "index": o.seed,
                "session_id": str(o.extra.get("label", "")),
                "success": o.success,
                "score": o.score,
                "points": o.report.points,
                "stages": [
                    {"name": s.name, "points": s.points, "achieved": s.achieved, "counted": s.counted}
                    for s in o.report.stages
                ],
                "steps": r.result.steps,
                "plans": r.result.plans,
                "failure": o.failure,
                "release_height_m": o.release_height_m,
                "clamps": o.clamps,
                "unreachable_ticks": o.unreachable_ticks,
            }
        )
    return pa.Table.from_pylist(rows, schema=ROLLOUT_SCHEMA)


def timing_rows(results: Sequence[JobResult]) -> pa.Table:
    """The measured seconds of each rollout, one row per rollout in the order of ``rollout_rows``."""
    rows = []
    for r in results:
        o, sec = r.result.outcome, r.result.seconds
        rows.append(
            {
                "task": o.task,
                "index": o.seed,
                "session_id": str(o.extra.get("label", "")),
                "wall_s": r.result.wall_s,
                "render_s": float(sec.get("render", 0.0)),
                "physics_s": float(sec.get("physics", 0.0)),
                "ik_s": float(sec.get("ik", 0.0)),
                "policy_s": float(sec.get("policy", 0.0)),
            }
        )
    return pa.Table.from_pylist(rows, schema=TIMING_SCHEMA)


def timing_summary(timings: pa.Table) -> str:
    """One line: the rollouts' total wall time and its parts (what ``motiontrans evaluate`` prints)."""
    total = {name: float(sum(timings[name].to_pylist())) for name in TIMING_SCHEMA.names[3:]}
    parts = ", ".join(f"{name.removesuffix('_s')} {total[name]:.1f} s" for name in TIMING_SCHEMA.names[4:])
    return f"{timings.num_rows} rollouts: {total['wall_s']:.1f} s of rollout wall time ({parts})"


def write_parquet_atomic(path: Path, table: pa.Table) -> None:
    import io

    import pyarrow.parquet as pq

    buf = io.BytesIO()
    pq.write_table(table, buf, compression="zstd")
    write_bytes_atomic(path, buf.getvalue())


def table_markdown(metrics: dict[str, Any], header: str, replayable: dict[str, Any] | None = None) -> str:
    """The per-task table; ``replayable``: a replay run's metrics, shown as the SR of replay per
    human task (how robot-executable its transformed human motions are, before any learning)."""
    extra = replayable is not None
    head = "| task | side | rollouts | SR | Score |" + (" replayable |" if extra else "")
    lines = [header, "", head, "|---|---|---|---|---|" + ("---|" if extra else "")]
    for name, t in metrics["tasks"].items():
        row = f"| {name} | {t['embodiment']} | {t['rollouts']} | {t['sr']:.2f} | {t['score']:.3f} |"
        if replayable is not None:
            replay = replayable["tasks"].get(name)
            row += f" {replay['sr']:.2f} |" if replay is not None else " - |"
        lines.append(row)
    m = metrics["mean"]
    for side in ("human", "robot"):
        if m[f"{side}_tasks"]:
            row = (
                f"| **mean {side}** | {side} | {m[f'{side}_tasks']} tasks | "
                f"{m[f'{side}_sr']:.2f} | {m[f'{side}_score']:.3f} |"
            )
            lines.append(row + (" |" if extra else ""))
    return "\n".join(lines) + "\n"


def write_contact_sheet(path: Path, results: Sequence[JobResult]) -> None:
    """One row per rollout: its first, middle and last frame, labelled with the outcome."""
    import cv2

    shown = [r for r in results if r.frames]
    if not shown:  # still a file (a blank tile): the stages declare it an output
        _write_png(path, np.full((32, 96, 3), 24, dtype=np.uint8))
        return
    h, w = shown[0].frames[0].shape[:2]
    sheet = np.full((len(shown) * h, 3 * w, 3), 24, dtype=np.uint8)
    for row, r in enumerate(shown):
        o = r.result.outcome
        verdict = "ok" if o.success else o.failure
        for col, frame in enumerate(r.frames):
            tile = np.ascontiguousarray(frame)
            if col == 0:
                label = f"{o.task} #{o.seed} {verdict} {o.score:.2f}"
                cv2.rectangle(tile, (0, 0), (w, 14), (0, 0, 0), thickness=-1)
                cv2.putText(
                    tile, label, (3, 10), cv2.FONT_HERSHEY_SIMPLEX, 0.32, (255, 255, 255), 1, cv2.LINE_AA
                )
            sheet[row * h : (row + 1) * h, col * w : (col + 1) * w] = tile
    _write_png(path, sheet)


def _write_png(path: Path, rgb: np.ndarray) -> None:
    import cv2

    ok, png = cv2.imencode(".png", cv2.cvtColor(rgb, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    write_bytes_atomic(path, png.tobytes())


@dataclass(frozen=True)
class EvaluationResult:
    metrics: dict[str, Any]
    results: list[JobResult]
    table: str
    timings: pa.Table  # TIMING_SCHEMA, also in timings.parquet


def evaluate(
    config: EvaluateConfig,
    out_dir: Path | str,
    *,
    checkpoint: Path | str | None = None,
    replay: ReplayInputs | None = None,
    replayable: Path | str | None = None,
    labels: LabelInputs | None = None,
) -> EvaluationResult:
    """Run the evaluation and write ``out_dir`` (see the module docstring). ``replayable``: a replay
    run's metrics.json, whose SR per human task becomes the table's "replayable" column.
    ``replay`` / ``labels``: where policy replay / labels finds its episodes."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    spec = PolicySpec(
        config.policy,
        Path(checkpoint) if checkpoint is not None else None,
        transport=config.transport,
        url=config.server_url,
    )
    header = f"Evaluation of policy `{config.policy}`"
    if config.policy == "model":
        from motiontrans.policy.checkpoint import read_metadata

        assert spec.checkpoint is not None
        meta = read_metadata(spec.checkpoint)
        missing = [t for t in config.tasks if t not in meta["tasks"]]
        if missing:
            raise ConfigError(
                f"evaluate.tasks: the model at {spec.checkpoint} was not trained on {', '.join(missing)}"
            )
        steps = meta.get("training", {}).get("steps", "?")
        header += f" ({spec.checkpoint}, trained for {steps} steps)"
    if config.policy == "replay":
        header += ", the human episodes in their own scenes (replayable: SR of replay per human task)"
    elif config.policy == "labels":
        header += ", the robot episodes' own action chunks in their own scenes (the oracle)"
    elif config.arrangement_source == "recorded":
        header += f", the first {config.arrangements} robot episodes a task in their own recorded scenes"
    else:
        header += (
            f", seed set {config.seed_set}, scene {config.scene}, {config.arrangements} arrangements a task"
        )
    # The folder exists (empty) with evaluate.record off as well: the stages declare it an output.
    recordings = out / ROLLOUTS_DIR
    recordings.mkdir(parents=True, exist_ok=True)
    for stale in recordings.glob("*.mcap"):  # a rerun writes the current set only
        os.unlink(stale)
    todo = jobs(config, replay, labels)
    if not todo and config.policy not in ("replay", "labels"):
        raise ConfigError(f"evaluate: nothing to roll out for tasks {', '.join(config.tasks)}")
    if not todo:  # no episode of that side: nothing to replay, and the evaluation says so (no rows)
        side = "human" if config.policy == "replay" else "robot"
        log.info(
            "evaluate: no %s episode of %s to %s: an empty evaluation",
            side,
            ", ".join(config.tasks),
            config.policy,
        )
    with contextlib.ExitStack() as stack:
        if config.policy == "model" and config.transport == "server" and not config.server_url:
            assert spec.checkpoint is not None
            server = stack.enter_context(PolicyServerProcess(spec.checkpoint))
            spec = dataclasses.replace(spec, url=server.url)
        results = list(run_jobs(config, spec, out, todo))
    outcomes: list[RolloutOutcome] = [r.result.outcome for r in results]
    metrics = write_metrics(out / "metrics.json", outcomes, release_heights=True)
    write_parquet_atomic(out / "rollouts.parquet", rollout_rows(config, results))
    timings = timing_rows(results)
    write_parquet_atomic(out / TIMINGS_FILE, timings)
    import json

    replay_metrics = json.loads(Path(replayable).read_text()) if replayable is not None else None
    table = table_markdown(metrics, header, replay_metrics)
    write_bytes_atomic(out / "table.md", table.encode())
    write_bar_plot(out / "tasks.png", metrics, header.split(",")[0])
    write_contact_sheet(out / "contact_sheet.png", results)
    return EvaluationResult(metrics, results, table, timings)
