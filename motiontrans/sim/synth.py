"""The ``synth`` stage: a deterministic synthetic collection campaign.

For every task of the config, ``episodes`` sessions of the task's embodiment are recorded:

- robot tasks: scripted teleoperation episodes (``<task>-r####``), each with its own fixed camera;
- human tasks: takes grouped by headset mount. Each group of ``takes_per_mount`` takes starts with
  a fresh mount (``sample_mount``) and a VR -> camera calibration session recorded with it
  (``<task>-c##``); its takes (``<task>-h####``) use the *same* mount, name that calibration session,
  and each take looks at the table from a new viewpoint;
- ``robot_demos`` (off by default): robot teleoperation episodes of human tasks as well
  (``<task>-r####``, recorded like a robot task's), the few-shot finetuning demos. The task's
  scripted plan in the robot style drives them, the same plan the ``scripted`` evaluation rolls out,
  so a task's own robot strategy serves both.

Everything is seeded from (config seed, task, episode index, purpose), never from the wall clock,
so the same config writes byte-identical files. Every session is validated after writing. The
campaign manifest ``synth_manifest.json`` lists the sessions with their scores.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from types import MappingProxyType
from typing import Any

import numpy as np

from motiontrans.config import added_field, from_mapping, to_mapping
from motiontrans.errors import ConfigError
from motiontrans.human.hand import (
    ADULT_HAND_LENGTH_M,
    ADULT_HAND_LENGTH_SD_M,
    operator_hand_length,
    skeleton_of_length,
)
from motiontrans.io import write_bytes_atomic, write_json_atomic
from motiontrans.sim.calibration_session import DEFAULT_ANCHOR_NOISE_MM, DEFAULT_START_NS
from motiontrans.sim.camera import CameraIntrinsics
from motiontrans.sim.episode import episode_rng
from motiontrans.sim.headset import sample_mount
from motiontrans.sim.recorders import (
    RecorderConfig,
    SessionSummary,
    record_human_session,
    record_robot_session,
)
from motiontrans.sim.scenes import DEFAULT_SCENE, SCENES
from motiontrans.sim.tasks import MECHANISM_STUDY_TASKS, TASKS, Task, TaskEmbodiment

MANIFEST_NAME = "synth_manifest.json"
_NOT_IN_MANIFEST = ("workers",)  # how the campaign was run, not what it is
MIXED_SCENES = "mixed"
SECONDS_NS = 1_000_000_000
SESSION_SLOT_S = 60  # device-clock spacing of consecutive sessions of one task
TASK_SLOT_S = 24 * 3600  # device-clock spacing of tasks


@dataclass(frozen=True)
class SynthConfig:
    """Params section ``synth``."""

    tasks: tuple[str, ...] = MECHANISM_STUDY_TASKS
    episodes: int = 2  # sessions per task
    scene: str = DEFAULT_SCENE  # a scene name, or "mixed": each robot episode / human mount group draws one
    seed: int = 0
    width: int = 1280
    height: int = 720
    anchor_noise_mm: float = DEFAULT_ANCHOR_NOISE_MM  # calibration: anchor placement noise (per axis)
    takes_per_mount: int = 5  # human takes sharing one headset mount and calibration session
    calibration_frames: int = 10
    abandon_share: float = 0.0  # share of sessions the operator discards (abandon event)
    distractor_share: float | None = None  # share of episodes with clutter; None: the scene's own
    jpeg_quality: int = 90
    # Simulated operators: each human mount group (its calibration session and takes) is recorded by
    # one of ``operators``, drawn per group; operator i's hand length is drawn once from adult hand
    # anthropometry (motiontrans.human.hand: N(mean, sd) clipped to +-2 sd), from (seed, i) alone.
    operators: int = 4
    hand_length_m: float = ADULT_HAND_LENGTH_M  # mean, wrist crease to the middle fingertip
    hand_length_sd_m: float = ADULT_HAND_LENGTH_SD_M  # 0: every operator has the mean hand
    # Robot demos of human tasks, {task: episodes}: the few-shot finetuning data (paper: 5 or 20 a
    # task). Zero-shot training leaves them out (loader.exclude_robot_tasks).
    robot_demos: Mapping[str, int] = added_field(default_factory=lambda: MappingProxyType({}))
    # Sessions per robot task (None: ``episodes``). Robot demos are cheap in simulation and a policy
    # needs tens of them a task to learn a task; human tasks keep ``episodes``.
    robot_episodes: int | None = added_field(None)
    # Recording processes (tasks in parallel); the files do not depend on it.
    workers: int = added_field(1)
    # Robot demos with corrections: in this share of a robot task's episodes (drawn from (seed,
    # task, index)), the end of every free-motion move is shifted by N(0, sigma) per table axis and
    # the next move corrects it (motiontrans.sim.episode.perturb_free_motions). 0: none.
    robot_correction_share: float = added_field(0.0)
    robot_correction_sigma_m: float = added_field(0.02)

    def episodes_of(self, task: str) -> int:
        """Sessions of one task: ``robot_episodes`` for a robot task when set, else ``episodes``."""
        if self.robot_episodes is not None and TASKS.get(task).embodiment == "robot":
            return self.robot_episodes
        return self.episodes

    def __post_init__(self) -> None:
        unknown = [t for t in self.tasks if t not in TASKS]
        if unknown:
            raise ConfigError(
                f"synth.tasks: unknown task(s) {', '.join(unknown)} (known: {', '.join(TASKS)})"
            )
        if len(set(self.tasks)) != len(self.tasks):
            raise ConfigError("synth.tasks: a task is listed twice")
        not_human = [t for t in self.robot_demos if t not in self.tasks or TASKS.get(t).embodiment != "human"]
        if not_human:
            raise ConfigError(
                f"synth.robot_demos: {', '.join(not_human)} not among the human tasks of synth.tasks "
                "(robot tasks have robot episodes already)"
            )
        if any(n < 0 for n in self.robot_demos.values()):
            raise ConfigError("synth.robot_demos: episodes must be >= 0")
        if self.scene != MIXED_SCENES and self.scene not in SCENES:
            raise ConfigError(
                f"synth.scene: unknown scene {self.scene!r} (known: {', '.join(SCENES)}, mixed)"
            )
        checks = [
            (self.episodes >= 0, "episodes must be >= 0"),
            (self.robot_episodes is None or self.robot_episodes >= 0, "robot_episodes must be >= 0"),
            (self.workers >= 1, "workers must be >= 1"),
            (self.width >= 16 and self.height >= 16, "width and height must be >= 16 px"),
            (self.anchor_noise_mm >= 0, "anchor_noise_mm must be >= 0"),
            (self.takes_per_mount >= 1, "takes_per_mount must be >= 1"),
            (self.calibration_frames >= 1, "calibration_frames must be >= 1"),
            (0.0 <= self.abandon_share <= 1.0, "abandon_share must be in [0, 1]"),
            (0.0 <= self.robot_correction_share <= 1.0, "robot_correction_share must be in [0, 1]"),
            (self.robot_correction_sigma_m >= 0, "robot_correction_sigma_m must be >= 0"),
            (
                self.distractor_share is None or 0.0 <= self.distractor_share <= 1.0,
                "distractor_share must be in [0, 1]",
            ),
            (1 <= self.jpeg_quality <= 100, "jpeg_quality must be in 1..100"),
            (self.operators >= 1, "operators must be >= 1"),
            (
                self.hand_length_m - 2 * self.hand_length_sd_m >= 0.12
                and self.hand_length_m + 2 * self.hand_length_sd_m <= 0.26
                and self.hand_length_sd_m >= 0,
                "hand_length_m +- 2 hand_length_sd_m must lie in 0.12 .. 0.26 m (an adult hand)",
            ),
        ]
        for ok, message in checks:
            if not ok:
                raise ConfigError(f"synth: {message}")

    @property
    def intrinsics(self) -> CameraIntrinsics:
        return CameraIntrinsics.zed2_like(self.width, self.height)

    @property
    def calibration_intrinsics(self) -> CameraIntrinsics:
        """Calibration sessions are recorded at the ZED's native 1280x720 at least: the ChArUco
        board is not detectable at small sizes, and vr_to_camera does not depend on the size."""
        if self.width >= 1280 and self.height >= 720:
            return self.intrinsics
        return CameraIntrinsics.zed2_like(1280, 720)


@dataclass
class SynthResult:
    out_dir: Path
    sessions: list[SessionSummary] = field(default_factory=list)
    calibrations: list[dict[str, Any]] = field(default_factory=list)
    first_frames: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def manifest_path(self) -> Path:
        return self.out_dir / MANIFEST_NAME


def session_ids(task: Task, index: int, takes_per_mount: int) -> tuple[str, str]:
    """(session id, calibration session id or "") of a task's episode ``index``."""
    if task.embodiment == "robot":
        return f"{task.name}-r{index:04d}", ""
    return f"{task.name}-h{index:04d}", f"{task.name}-c{index // takes_per_mount:02d}"


def operator_hand_lengths(config: SynthConfig) -> dict[str, float]:
    """Hand length (m) of every simulated operator, by name; deterministic per (seed, operator)."""
    return {
        operator_name(i): operator_hand_length(
            episode_rng(config.seed, "operator", i), config.hand_length_m, config.hand_length_sd_m
        )
        for i in range(config.operators)
    }


def operator_name(index: int) -> str:
    return f"sim-operator-{index:02d}"


def group_operator(config: SynthConfig, task: str, group: int) -> str:
    """The operator who records a task's human mount group."""
    return operator_name(int(episode_rng(config.seed, task, "operator", group).integers(config.operators)))


def plan_sessions(config: SynthConfig) -> int:
    """Number of sessions (takes + calibrations) the config writes."""
    total = 0
    for name in config.tasks:
        total += config.episodes_of(name)
        if TASKS.get(name).embodiment == "human" and config.episodes:
            total += math.ceil(config.episodes / config.takes_per_mount)
        total += config.robot_demos.get(name, 0)
    return total


def robot_demo_slot(config: SynthConfig, index: int) -> int:
    """Device-clock slot of a human task's robot demo ``index``: after every human slot of the task
    (one per take and per calibration session)."""
    groups = math.ceil(config.episodes / config.takes_per_mount)
    return groups * (config.takes_per_mount + 1) + index


class _Worlds:
    """One compiled world + renderer (+ robot rig) per (scene, task, embodiment), reused across
    episodes. The embodiment is the task's own unless given (a robot demo of a human task)."""

    def __init__(self, intrinsics: CameraIntrinsics) -> None:
        self.intrinsics = intrinsics
        self._cache: dict[tuple[str, str, str], tuple[Any, Any, Any]] = {}

    def get(self, scene_name: str, task: Task, embodiment: TaskEmbodiment | None = None):
        embodiment = embodiment or task.embodiment
        key = (scene_name, task.name, embodiment)
        if key not in self._cache:
            from motiontrans.sim.render import EgoRenderer
            from motiontrans.sim.robot_demo import RobotRig
            from motiontrans.sim.world import World

            world = World(SCENES.get(scene_name), task.props, embodiment, self.intrinsics)
            rig = RobotRig(world) if embodiment == "robot" else None
            self._cache[key] = (world, EgoRenderer(world), rig)
        return self._cache[key]

    def close(self) -> None:
        for _, renderer, _ in self._cache.values():
            renderer.close()
        self._cache.clear()


def _scene_for(config: SynthConfig, *parts: object) -> str:
    if config.scene != MIXED_SCENES:
        return config.scene
    names = SCENES.names()
    return names[int(episode_rng(config.seed, *parts, "scene").integers(len(names)))]


def _waypoint_noise(config: SynthConfig, task: str, index: int) -> float:
    """The correction sigma of robot episode ``index`` of ``task`` (0: a clean demonstration)."""
    share = config.robot_correction_share
    drawn = share > 0 and episode_rng(config.seed, task, index, "correction").uniform() < share
    return config.robot_correction_sigma_m if drawn else 0.0


def _abandon(config: SynthConfig, task: str, index: int) -> bool:
    return (
        config.abandon_share > 0
        and episode_rng(config.seed, task, index, "abandon").uniform() < config.abandon_share
    )


def _validate(path: Path) -> None:
    from motiontrans.recording import validate_file

    result = validate_file(path)
    # An abandoned take is written on purpose; everything else must be a valid session.
    if not result.ok and result.code != "abandoned":
        raise RuntimeError(f"synth wrote an invalid session: {result.one_line()}")


@dataclass
class _TaskRecording:
    """What recording one task's sessions gave: its summaries (first frames dropped), calibration
    entries and the first frame of its first session (for the preview)."""

    sessions: list[SessionSummary] = field(default_factory=list)
    calibrations: list[dict[str, Any]] = field(default_factory=list)
    first_frame: np.ndarray | None = None


def synth(
    config: SynthConfig, out_dir: Path | str, *, preview: Path | str | None = None, progress: bool = False
) -> SynthResult:
    """Record the campaign into ``out_dir`` (``<session_id>.mcap`` + ``.truth.json`` each, and the
    manifest); optionally a PNG contact sheet of each task's first frame at ``preview``.

    Tasks are recorded by ``config.workers`` processes, a task wholly by one of them: a task's
    sessions reuse that task's own worlds in the same order whatever the worker count, so the files
    are the same bytes with 1 worker or many."""
    from tqdm import tqdm

    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    result = SynthResult(out)
    bar = tqdm(total=plan_sessions(config), disable=not progress, unit="session", desc="synth")
    try:
        for name, recorded in zip(config.tasks, _record_tasks(config, out), strict=True):
            result.sessions.extend(recorded.sessions)
            result.calibrations.extend(recorded.calibrations)
            if recorded.first_frame is not None:
                result.first_frames[name] = recorded.first_frame
            bar.update(len(recorded.sessions) + len(recorded.calibrations))
    finally:
        bar.close()
    write_json_atomic(result.manifest_path, manifest(config, result))
    if preview is not None:
        write_preview(preview, result.first_frames, config.tasks)
    return result


def _record_tasks(config: SynthConfig, out: Path) -> Iterator[_TaskRecording]:
    """Each task's recording, in ``config.tasks`` order."""
    jobs = list(enumerate(config.tasks))
    workers = min(config.workers, len(jobs))
    if workers <= 1:
        worlds = _Worlds(config.intrinsics)
        try:
            for t_index, name in jobs:
                yield _record_task(config, out, t_index, name, worlds)
        finally:
            worlds.close()
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    # spawn: a forked MuJoCo GL context is not usable in the child; the config travels as its
    # mapping (its read-only mappings do not pickle)
    mapping = to_mapping(config)
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as pool:
        yield from pool.map(
            _record_task_alone, *zip(*[(mapping, out, i, name) for i, name in jobs], strict=True)
        )


def _record_task_alone(mapping: dict[str, Any], out: Path, t_index: int, name: str) -> _TaskRecording:
    """:func:`_record_task` of a worker process: the config from its mapping, worlds of its own."""
    config = from_mapping(SynthConfig, mapping, where="synth")
    worlds = _Worlds(config.intrinsics)
    try:
        return _record_task(config, out, t_index, name, worlds)
    finally:
        worlds.close()


def _record_task(config: SynthConfig, out: Path, t_index: int, name: str, worlds: _Worlds) -> _TaskRecording:
    """Every session of task ``name`` (the ``t_index``-th of the campaign): its episodes, human mount
    groups' calibration sessions and robot demos, each validated after writing."""
    from motiontrans.sim.calibration_session import record_calibration_session

    recorder = RecorderConfig(jpeg_quality=config.jpeg_quality)
    hand_lengths = operator_hand_lengths(config)
    recorded = _TaskRecording()
    task = TASKS.get(name)
    base_ns = DEFAULT_START_NS + t_index * TASK_SLOT_S * SECONDS_NS
    mount = None
    for index in range(config.episodes_of(name)):
        session_id, calib_id = session_ids(task, index, config.takes_per_mount)
        rng = episode_rng(config.seed, name, index)
        abandon = _abandon(config, name, index)
        if task.embodiment == "robot":
            scene = _scene_for(config, name, index)
            world, renderer, rig = worlds.get(scene, task)
            start_ns = base_ns + index * SESSION_SLOT_S * SECONDS_NS
            summary = record_robot_session(
                out / f"{session_id}.mcap",
                world=world,
                rig=rig,
                renderer=renderer,
                task=task,
                rng=rng,
                session_id=session_id,
                config=recorder,
                start_ns=start_ns,
                abandon=abandon,
                distractor_share=config.distractor_share,
                waypoint_noise_m=_waypoint_noise(config, name, index),
            )
        else:
            group, k = divmod(index, config.takes_per_mount)
            scene = _scene_for(config, name, "group", group)
            slot = group * (config.takes_per_mount + 1)
            if k == 0:
                mount = sample_mount(episode_rng(config.seed, name, "mount", group))
                calib_path = out / f"{calib_id}.mcap"
                record_calibration_session(
                    calib_path,
                    session_id=calib_id,
                    T_headset_camera=mount,
                    intrinsics=config.calibration_intrinsics,
                    anchor_noise_mm=config.anchor_noise_mm,
                    rng=episode_rng(config.seed, name, "calibration", group),
                    n_frames=config.calibration_frames,
                    camera_serial=recorder.camera_serial,
                    headset_serial=recorder.headset_serial,
                    start_ns=base_ns + slot * SESSION_SLOT_S * SECONDS_NS,
                )
                _validate(calib_path)
                recorded.calibrations.append({"session_id": calib_id, "task": name, "file": calib_path.name})
            assert mount is not None
            world, renderer, _ = worlds.get(scene, task)
            operator = group_operator(config, name, group)
            summary = record_human_session(
                out / f"{session_id}.mcap",
                world=world,
                renderer=renderer,
                task=task,
                rng=rng,
                session_id=session_id,
                calibration_session_id=calib_id,
                T_headset_camera=mount,
                config=recorder,
                start_ns=base_ns + (slot + 1 + k) * SESSION_SLOT_S * SECONDS_NS,
                abandon=abandon,
                distractor_share=config.distractor_share,
                skeleton=skeleton_of_length(hand_lengths[operator]),
                operator=operator,
            )
        _validate(summary.path)
        if recorded.first_frame is None and summary.first_rgb is not None:
            recorded.first_frame = summary.first_rgb
        summary.first_rgb = None
        recorded.sessions.append(summary)
    for index in range(config.robot_demos.get(name, 0)):
        summary = _record_robot_demo(config, out, worlds, recorder, task, index, base_ns)
        _validate(summary.path)
        summary.first_rgb = None
        recorded.sessions.append(summary)
    return recorded


def _record_robot_demo(
    config: SynthConfig,
    out: Path,
    worlds: _Worlds,
    recorder: RecorderConfig,
    task: Task,
    index: int,
    base_ns: int,
) -> SessionSummary:
    """Robot demo ``index`` of a human task: its own seeds ("robot" in every draw), so the human
    takes of the task are the same with or without it."""
    session_id = f"{task.name}-r{index:04d}"
    scene = _scene_for(config, task.name, "robot", index)
    world, renderer, rig = worlds.get(scene, task, "robot")
    return record_robot_session(
        out / f"{session_id}.mcap",
        world=world,
        rig=rig,
        renderer=renderer,
        task=task,
        rng=episode_rng(config.seed, task.name, "robot", index),
        session_id=session_id,
        config=recorder,
        start_ns=base_ns + robot_demo_slot(config, index) * SESSION_SLOT_S * SECONDS_NS,
        abandon=False,
        distractor_share=config.distractor_share,
    )


def manifest(config: SynthConfig, result: SynthResult) -> dict[str, Any]:
    sessions = sorted((s.as_dict() for s in result.sessions), key=lambda d: d["session_id"])
    per_task: dict[str, dict[str, float]] = {}
    for name in config.tasks:
        task = TASKS.get(name)
        mine = [s for s in result.sessions if s.task == name and s.kind == task.embodiment]
        demos = [s for s in result.sessions if s.task == name and s.kind != task.embodiment]
        for key, group in ((name, mine), (f"{name}/robot_demos", demos)):
            if group:
                per_task[key] = {
                    "sessions": len(group),
                    "success_rate": sum(s.success for s in group) / len(group),
                    "mean_score": sum(s.score for s in group) / len(group),
                }
    return {
        "config": {k: v for k, v in to_mapping(config).items() if k not in _NOT_IN_MANIFEST},
        "sessions": sessions,
        "calibrations": sorted(result.calibrations, key=lambda d: d["session_id"]),
        "operators": {
            name: {"hand_length_m": length} for name, length in operator_hand_lengths(config).items()
        },
        "tasks": per_task,
        "counts": {
            "robot": sum(s.kind == "robot" for s in result.sessions),
            "human": sum(s.kind == "human" for s in result.sessions),
            "calibration": len(result.calibrations),
            "abandoned": sum(s.abandoned for s in result.sessions),
        },
    }


def write_preview(
    path: Path | str,
    frames: dict[str, np.ndarray],
    order: Iterable[str],
    tile: tuple[int, int] = (320, 180),
    columns: int = 4,
) -> Path:
    """A PNG contact sheet: each task's first frame, labelled with the task name and embodiment."""
    import cv2

    names = [n for n in order if n in frames]
    if not names:
        raise ValueError("no frames to preview")
    w, h = tile
    rows = math.ceil(len(names) / columns)
    sheet = np.full((rows * h, min(columns, len(names)) * w, 3), 24, dtype=np.uint8)
    for i, name in enumerate(names):
        img = cv2.resize(frames[name], (w, h), interpolation=cv2.INTER_AREA)
        label = f"{name} ({TASKS.get(name).embodiment})"
        cv2.rectangle(img, (0, 0), (w, 20), (0, 0, 0), thickness=-1)
        cv2.putText(img, label, (5, 14), cv2.FONT_HERSHEY_SIMPLEX, 0.45, (255, 255, 255), 1, cv2.LINE_AA)
        r, c = divmod(i, columns)
        sheet[r * h : (r + 1) * h, c * w : (c + 1) * w] = img
    ok, png = cv2.imencode(".png", cv2.cvtColor(sheet, cv2.COLOR_RGB2BGR))
    if not ok:
        raise RuntimeError("PNG encoding failed")
    path = Path(path)
    write_bytes_atomic(path, png.tobytes())
    return path


def config_with(config: SynthConfig, **changes: Any) -> SynthConfig:
    """A copy of ``config`` with some fields replaced (validated again)."""
    return dataclasses.replace(config, **changes)
