"""Why a replayed human episode fails: the replay's rollout re-run with per-tick data, per stage.

``motiontrans replay-report`` (``commands/replay_report.py``) re-runs each ``replay`` job of an
evaluation exactly as ``evaluate --policy replay`` does (:meth:`RolloutWorker.replay`, the same
loop config; no frames rendered, replay never looks) with a :class:`ContactProbe` on every tick, and
reads the rollout's :class:`~motiontrans.sim.progress.Trace`. For each replay it writes one PNG and
a section of ``report.md``:

- the hand closure over the replay's time: the human's (the simulated person's finger flexion,
  from the recording's ``.truth.json``, on the replay's clock: prepared frame k plays at k / fps,
  its human time is its ``source_t_ns``), the prepared episode's (the grasp rule's closure of the
  retargeted joints) and the commanded one, with the grasp rule's thresholds: does the hand open
  at the end, and is the human's release inside the prepared episode or cut / slowed past its end;
- the paths, seen from above and in height: the human wrist (truth), the prepared hand-base
  targets, the robot's measured hand base and fingertip, each task prop;
- the normal contact force between the hand and each task prop (MuJoCo contacts), with its value
  at the grasp and the release;
- for tasks with one point the hand must reach (a pick's grasp point, a press point): the distance
  of the grasp point / fingertip to it and the offset at the closest approach;
- the rubric's stages and the first one missed.

``summary.json`` holds every number of the markdown (sorted keys, rounded: equal runs give equal
bytes). The re-run must reproduce the evaluation: each replay's success and score are checked
against the run's ``rollouts.parquet`` when one is given.
"""

from __future__ import annotations

import dataclasses
import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from motiontrans.errors import MotionTransError
from motiontrans.evaluate.policies import PolicySpec
from motiontrans.evaluate.replay import ReplayData
from motiontrans.evaluate.rollout import run_rollout
from motiontrans.evaluate.run import EvaluateConfig, Job, ReplayInputs, RolloutWorker, jobs
from motiontrans.geometry import FloatArray
from motiontrans.io import write_bytes_atomic, write_json_atomic
from motiontrans.sim.env import MotionTransEnv
from motiontrans.sim.grasp import GRASP_RULE, robot_closure
from motiontrans.sim.progress import Trace
from motiontrans.sim.robot_demo import ROBOT_HZ

REPORT_FILE = "report.md"
SUMMARY_FILE = "summary.json"
# A grasp or release force: the largest hand-prop normal force within this many ticks of the event
# (the fingers settle on the surface over a few servo ticks).
_EVENT_WINDOW_TICKS = 3


@dataclass(frozen=True)
class ReportConfig:
    dpi: int = 90
    width_in: float = 13.0
    height_in: float = 7.5


class ContactProbe:
    """A rollout sink: per tick, the robot's hand base (world) and the summed normal force between
    the hand's geoms and each task prop's."""

    every_frame = False

    def __init__(self) -> None:
        self.forces: list[FloatArray] = []
        self.hand_base: list[FloatArray] = []

    def start(self, env: MotionTransEnv) -> None:
        self.forces, self.hand_base = [], []

    def tick(self, env: MotionTransEnv, image: np.ndarray) -> None:
        import mujoco

        world = env.world
        m, d = world.model, world.data
        out = np.zeros(len(env.task.props))
        index = {name: i for i, name in enumerate(p.name for p in env.task.props)}
        wrench = np.zeros(6)
        for i in range(d.ncon):
            g1, g2 = int(d.contact.geom[i, 0]), int(d.contact.geom[i, 1])
            hand1, hand2 = bool(world.geom_is_hand[g1]), bool(world.geom_is_hand[g2])
            if hand1 == hand2:
                continue
            prop = int(world.geom_prop[g2 if hand1 else g1])
            name = world.prop_names[prop] if prop >= 0 else ""
            if name in index:
                mujoco.mj_contactForce(m, d, i, wrench)
                out[index[name]] += abs(float(wrench[0]))  # the contact frame's normal component
        self.forces.append(out)
        self.hand_base.append(np.asarray(env.rig.hand_base_pose()[:3, 3], dtype=np.float64).copy())

    def end(self, env: MotionTransEnv, outcome: Any) -> None:
        return None


@dataclass(frozen=True)
class HumanTruth:
    """The simulated person's own motion (``.truth.json``): time, closure, wrist (world)."""

    t_ns: np.ndarray
    closure: FloatArray
    wrist: FloatArray  # (N, 3) world
    success: bool


@dataclass
class ReplayRun:
    """One replay's rollout with what it needs to be explained."""

    job: Job
    data: ReplayData  # the trimmed episode that was replayed
    dropped: int
    source_t_ns: np.ndarray  # the trimmed episode's human time per prepared frame
    trace: Trace
    forces: FloatArray  # (ticks, props)
    hand_base: FloatArray  # (ticks, 3) world
    stages: list[tuple[str, bool]]
    success: bool
    score: float
    failure: str
    max_steps: int
    target: tuple[str, str, FloatArray] | None  # (label, which hand point, world point)
    truth: HumanTruth | None
    props: tuple[str, ...] = field(default=())


def load_truth(recording: Path) -> HumanTruth | None:
    """The simulated person's motion, or None for a recording without a truth sidecar (real data)."""
    from motiontrans.sim.calibration_session import truth_path
    from motiontrans.sim.human_demo import human_closure
    from motiontrans.sim.recorders import T_WORLD_VR

    path = truth_path(recording)
    if not path.is_file():
        return None
    truth = json.loads(path.read_text())
    frames = truth["frames"]
    wrist = np.array([(T_WORLD_VR @ np.asarray(T))[:3, 3] for T in frames["T_vr_wrist"]])
    closure = np.array([human_closure(np.asarray(a, dtype=np.float64)) for a in frames["angles"]])
    return HumanTruth(
        np.asarray(frames["t_ns"], dtype=np.int64), closure, wrist, bool(truth.get("success", False))
    )


def reach_target(task_name: str, arrangement: Any) -> tuple[str, str, FloatArray] | None:
    """The one point a task's first stages ask the hand to reach, where there is one: (label,
    ``grasp`` | ``tip``, world point). Pick-place: the object's grasp point; press: the press point."""
    from motiontrans.sim.tasks.common import world_point
    from motiontrans.sim.tasks.pick_place import PICK_SPECS
    from motiontrans.sim.tasks.press import MOUSE_PRESS_POINT, STAPLER_PRESS_POINT

    presses = {"press_stapler": ("stapler", STAPLER_PRESS_POINT), "press_mouse": ("mouse", MOUSE_PRESS_POINT)}
    if task_name in PICK_SPECS:
        obj = PICK_SPECS[task_name].obj
        place = arrangement.placements[obj.name]
        return f"{obj.name} grasp point", "grasp", np.array([place.x, place.y, obj.grasp_z])
    if task_name in presses:
        prop, local = presses[task_name]
        return f"{prop} press point", "tip", np.asarray(world_point(arrangement.placements[prop], local))
    return None


def _source_times(job: Job, dropped: int) -> np.ndarray:
    import pyarrow.parquet as pq

    from motiontrans.evaluate.replay import FRAMES_FILE, ReplaySource

    assert isinstance(job.source, ReplaySource)
    table = pq.read_table(job.source.prepared / FRAMES_FILE, columns=["source_t_ns"])
    return np.asarray(table.column("source_t_ns").to_numpy(), dtype=np.int64)[dropped:]


def rerun(worker: RolloutWorker, job: Job) -> ReplayRun:
    """Roll one replay job out again as the evaluation did, with a :class:`ContactProbe`."""
    from motiontrans.evaluate.replay import ReplaySource
    from motiontrans.evaluate.run import policy_seed

    setup = worker.replay(job)
    env: MotionTransEnv = setup.env
    probe = ContactProbe()
    result = run_rollout(
        env,
        setup.policy,
        worker.config.loop(),
        job.index,
        policy_seed=policy_seed(worker.config, job),
        options=setup.options,
        sink=probe,
        robot=worker.robots[id(env)],
    )
    assert env.trace is not None and env.episode is not None and isinstance(job.source, ReplaySource)
    o = result.outcome
    return ReplayRun(
        job,
        setup.data,
        setup.dropped,
        _source_times(job, setup.dropped),
        env.trace,
        np.array(probe.forces),
        np.array(probe.hand_base),
        [(s.name, s.achieved) for s in o.report.stages],
        o.success,
        o.score,
        o.failure,
        env.episode.max_steps,
        reach_target(job.task, env.episode.arrangement),
        load_truth(job.source.recording),
        tuple(p.name for p in env.task.props),
    )


# ------------------------------------------------------------------------------------------------
# Numbers
# ------------------------------------------------------------------------------------------------
def replay_time(run: ReplayRun, t_ns: np.ndarray) -> FloatArray:
    """Human times on the replay's clock (prepared frame k at k / fps), extrapolated linearly at
    the slowdown past the episode's ends (what was trimmed away, or would play after its end)."""
    src = run.source_t_ns.astype(np.float64)
    k = np.arange(len(src), dtype=np.float64)
    if len(src) < 2:
        return np.zeros(len(t_ns))
    slope = (src[-1] - src[0]) / (len(src) - 1)  # human ns per prepared frame
    frac = np.interp(t_ns, src, k)
    frac = np.where(t_ns < src[0], (t_ns - src[0]) / slope, frac)
    frac = np.where(t_ns > src[-1], k[-1] + (t_ns - src[-1]) / slope, frac)
    return np.asarray(frac / run.data.fps, dtype=np.float64)


def human_release_s(run: ReplayRun) -> float | None:
    """When the person opened the hand after the grasp, on the replay's clock: the last fall of
    the human closure through the middle of its range, after its maximum (None: no closing)."""
    if run.truth is None:
        return None
    c = run.truth.closure
    lo, hi = float(c.min()), float(c.max())
    if hi - lo < 0.1:
        return None
    mid = 0.5 * (lo + hi)
    peak = int(np.argmax(c))
    after = np.flatnonzero((c[peak:-1] > mid) & (c[peak + 1 :] <= mid))
    if len(after) == 0:
        return None
    return float(replay_time(run, run.truth.t_ns[peak + after[-1] + 1 : peak + after[-1] + 2])[0])


def _held_object(trace: Trace) -> str:
    names = [h for h in trace.held if h]
    return max(sorted(set(names)), key=names.count) if names else ""


def _event_force(run: ReplayRun, prop: str, tick: int | None) -> float | None:
    if tick is None or prop not in run.props:
        return None
    j = run.props.index(prop)
    lo, hi = max(0, tick - _EVENT_WINDOW_TICKS), min(len(run.forces), tick + _EVENT_WINDOW_TICKS + 1)
    return float(run.forces[lo:hi, j].max())


def _round(x: float | None, digits: int = 3) -> float | None:
    return None if x is None or not math.isfinite(x) else round(float(x), digits)


def analyse(run: ReplayRun) -> dict[str, Any]:
    """The numbers of one replay (every value rounded: the summary's bytes are stable)."""
    trace = run.trace
    closure = np.array(trace.closure)
    prepared = np.array([robot_closure(q) for q in run.data.hand])
    held = _held_object(trace)
    grasp_tick = int(np.argmax(trace.held_mask(held))) if held else None
    release_tick = trace.release_index(held) if held else None
    end_s = run.data.duration_s
    release_h = human_release_s(run)
    first_missed = next((name for name, ok in run.stages if not ok), "")
    opened = np.flatnonzero(prepared <= GRASP_RULE.release_threshold)
    closed = np.flatnonzero(prepared >= GRASP_RULE.close_threshold)
    reopen = opened[opened > closed[0]] if len(closed) else np.zeros(0, dtype=np.int64)
    out: dict[str, Any] = {
        "task": run.job.task,
        "session": run.job.session_id,
        "success": run.success,
        "score": _round(run.score),
        "failure": run.failure,
        "first_missed": first_missed,
        "stages": {name: ok for name, ok in run.stages},
        "human_success": None if run.truth is None else run.truth.success,
        "dropped_frames": run.dropped,
        "episode_s": _round(end_s, 2),
        "rollout_s": _round((len(trace) - 1) / ROBOT_HZ, 2),
        "time_limit_s": _round(run.max_steps / ROBOT_HZ, 2),
        "prepared_closure_max": _round(float(prepared.max())),
        "prepared_closure_end": _round(float(prepared[-1])),
        "prepared_reopens_s": _round(float(reopen[0]) / run.data.fps, 2) if len(reopen) else None,
        "human_release_s": _round(release_h, 2),
        "human_release_in_episode": None if release_h is None else bool(release_h <= end_s),
        "held": held,
        "grasp_s": _round(grasp_tick / ROBOT_HZ, 2) if grasp_tick is not None else None,
        "release_s": _round(release_tick / ROBOT_HZ, 2) if release_tick is not None else None,
        "grasp_force_n": _round(_event_force(run, held, grasp_tick), 2),
        "release_force_n": _round(_event_force(run, held, release_tick), 2),
        "max_force_n": {p: _round(float(run.forces[:, j].max()), 2) for j, p in enumerate(run.props)},
        "closure_end": _round(float(closure[-1])),
    }
    if run.target is not None:
        label, which, point = run.target
        hand = trace.grasp() if which == "grasp" else trace.tip()
        d = np.linalg.norm(hand - point, axis=1)
        k = int(np.argmin(d))
        out["target"] = {
            "label": label,
            "hand_point": which,
            "closest_m": _round(float(d[k])),
            "closest_s": _round(k / ROBOT_HZ, 2),
            "offset_m": [_round(float(v)) for v in hand[k] - point],
            "point_z_m": _round(float(point[2])),
            "min_z_m": _round(float(hand[:, 2].min())),
        }
    for joint in trace.joint_names:
        values = trace.joint(joint)
        out.setdefault("joints", {})[joint] = {
            "start": _round(float(values[0])),
            "end": _round(float(values[-1])),
            "min": _round(float(values.min())),
            "max": _round(float(values.max())),
        }
    return out


# ------------------------------------------------------------------------------------------------
# Plots and the markdown
# ------------------------------------------------------------------------------------------------
def _name(run: ReplayRun) -> str:
    return f"{run.job.task}-{run.job.session_id}.png"


def plot_replay(run: ReplayRun, facts: dict[str, Any], path: Path, config: ReportConfig) -> None:
    """One replay's figure (see the module docstring), written as PNG."""
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    trace = run.trace
    t = np.arange(len(trace)) / ROBOT_HZ
    t_prep = np.arange(len(run.data.hand)) / run.data.fps
    world_targets = np.array([(run.data.T_world_camera @ T)[:3, 3] for T in run.data.T_camera_wrist])
    fig, axes = plt.subplots(2, 3, figsize=(config.width_in, config.height_in))
    verdict = "success" if run.success else f"fails at {facts['first_missed']} ({run.failure})"
    fig.suptitle(f"{run.job.task} {run.job.session_id}: score {run.score:.3f}, {verdict}", fontsize=11)

    ax = axes[0, 0]
    if run.truth is not None:
        ax.plot(replay_time(run, run.truth.t_ns), run.truth.closure, color="0.6", label="human (truth)")
    ax.plot(t_prep, [robot_closure(q) for q in run.data.hand], label="prepared (retargeted)")
    ax.plot(t, trace.closure, "--", label="commanded")
    ax.axhline(GRASP_RULE.close_threshold, color="g", lw=0.8, ls=":", label="close 0.3")
    ax.axhline(GRASP_RULE.release_threshold, color="r", lw=0.8, ls=":", label="release 0.2")
    ax.axvline(run.data.duration_s, color="k", lw=0.8, label="episode end")
    ax.axvline(run.max_steps / ROBOT_HZ, color="k", lw=0.8, ls="--", label="time limit")
    for key, colour in (("grasp_s", "g"), ("release_s", "r")):
        if facts[key] is not None:
            ax.axvline(facts[key], color=colour, lw=1.5, alpha=0.5)
    ax.set(title="hand closure", xlabel="replay time (s)", ylim=(-0.02, 1.02))
    ax.legend(fontsize=6, loc="upper left")

    ax = axes[0, 1]
    if run.truth is not None:
        ax.plot(run.truth.wrist[:, 0], run.truth.wrist[:, 1], color="0.6", label="human wrist")
    ax.plot(world_targets[:, 0], world_targets[:, 1], label="prepared hand base")
    ax.plot(run.hand_base[:, 0], run.hand_base[:, 1], "--", label="robot hand base")
    ax.plot(trace.tip()[:, 0], trace.tip()[:, 1], ":", label="robot fingertip")
    for prop in run.props:
        pos = trace.pos(prop)
        ax.plot(pos[:, 0], pos[:, 1], lw=2, alpha=0.6, label=prop)
        ax.plot(pos[-1, 0], pos[-1, 1], "o", ms=4)
    if run.target is not None:
        ax.plot(*run.target[2][:2], "kx", ms=8, label=run.target[0])
    ax.set(title="from above (world)", xlabel="x (m)", ylabel="y (m)", aspect="equal")
    ax.legend(fontsize=6, loc="upper right")

    ax = axes[0, 2]
    ax.plot(t_prep, world_targets[:, 2], label="prepared hand base")
    ax.plot(t, run.hand_base[:, 2], "--", label="robot hand base")
    ax.plot(t, trace.tip()[:, 2], ":", label="robot fingertip")
    ax.plot(t, trace.grasp()[:, 2], ":", label="robot grasp point")
    for prop in run.props:
        ax.plot(t, trace.pos(prop)[:, 2], lw=2, alpha=0.6, label=prop)
    if run.target is not None:
        ax.axhline(run.target[2][2], color="k", lw=0.8, ls=":", label=run.target[0])
    ax.set(title="height", xlabel="replay time (s)", ylabel="z (m)")
    ax.legend(fontsize=6, loc="upper right")

    ax = axes[1, 0]
    for j, prop in enumerate(run.props):
        ax.plot(t, run.forces[:, j], label=prop)
    held = np.array([bool(h) for h in trace.held])
    if held.any():
        ax.fill_between(t, 0, 1, where=held, transform=ax.get_xaxis_transform(), alpha=0.1, label="held")
    ax.set(title="hand contact normal force", xlabel="replay time (s)", ylabel="N")
    ax.legend(fontsize=6, loc="upper right")

    ax = axes[1, 1]
    if run.target is not None:
        label, which, point = run.target
        hand = trace.grasp() if which == "grasp" else trace.tip()
        for i, axis in enumerate("xyz"):
            ax.plot(t, hand[:, i] - point[i], label=f"{which} - target {axis}")
        ax.plot(t, np.linalg.norm(hand - point, axis=1), "k", label="distance")
        ax.axhline(0.0, color="0.5", lw=0.5)
        ax.set(title=f"{which} point to the {label}", xlabel="replay time (s)", ylabel="m")
        ax.legend(fontsize=6, loc="upper right")
    else:
        ax.set_axis_off()

    ax = axes[1, 2]
    for joint in trace.joint_names:
        ax.plot(t, np.degrees(trace.joint(joint)), label=joint)
    if trace.joint_names:
        ax.set(title="articulated joints", xlabel="replay time (s)", ylabel="deg")
        ax.legend(fontsize=6, loc="upper right")
    else:
        ax.axis("off")
        lines = [f"{'+' if ok else '-'} {name}" for name, ok in run.stages]
        ax.text(0.0, 1.0, "stages\n" + "\n".join(lines), va="top", family="monospace", fontsize=9)
    fig.tight_layout()
    buf = io.BytesIO()
    # no timestamps in the PNG's metadata: equal runs give equal bytes
    fig.savefig(buf, format="png", dpi=config.dpi, metadata={"Software": None})
    plt.close(fig)
    write_bytes_atomic(path, buf.getvalue())


def _fmt(x: Any, unit: str = "") -> str:
    if x is None:
        return "-"
    if isinstance(x, bool):
        return "yes" if x else "no"
    return f"{x}{unit}"


def markdown(facts: Sequence[dict[str, Any]], images: Sequence[str], header: str) -> str:
    """``report.md``: the per-task table, one row per replay, then each replay's numbers and plot."""
    lines = [header, ""]
    tasks: dict[str, list[dict[str, Any]]] = {}
    for f in facts:
        tasks.setdefault(f["task"], []).append(f)
    lines += ["| task | replays | SR | mean Score | first missed stages |", "|---|---|---|---|---|"]
    for task, rows in tasks.items():
        sr = sum(r["success"] for r in rows) / len(rows)
        score = sum(r["score"] for r in rows) / len(rows)
        missed = ", ".join(r["first_missed"] for r in rows if r["first_missed"]) or "-"
        lines.append(f"| {task} | {len(rows)} | {sr:.2f} | {score:.3f} | {missed} |")
    lines += [
        "",
        "| replay | outcome | first missed | human release / episode end (s) | prepared closure end "
        "| grasp / release (s) | force at grasp / release (N) | closest to target (m) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for f in facts:
        target = f.get("target")
        closest = f"{target['closest_m']} ({target['label']})" if target else "-"
        lines.append(
            f"| {f['task']} {f['session']} | {'ok' if f['success'] else f['failure']} {f['score']} "
            f"| {f['first_missed'] or '-'} | {_fmt(f['human_release_s'])} / {f['episode_s']} "
            f"| {f['prepared_closure_end']} | {_fmt(f['grasp_s'])} / {_fmt(f['release_s'])} "
            f"| {_fmt(f['grasp_force_n'])} / {_fmt(f['release_force_n'])} | {closest} |"
        )
    for f, image in zip(facts, images, strict=True):
        lines += ["", f"## {f['task']} {f['session']}", ""]
        stages = " ".join(f"{'+' if ok else '-'}{name}" for name, ok in f["stages"].items())
        lines.append(
            f"- outcome: score {f['score']}, {'success' if f['success'] else f['failure']}; stages {stages}"
        )
        lines.append(
            f"- the human demo itself: {_fmt(f['human_success'])}; frames cut at the start "
            f"(unreachable): {f['dropped_frames']}; episode {f['episode_s']} s, rollout "
            f"{f['rollout_s']} s of {f['time_limit_s']} s"
        )
        lines.append(
            f"- closure: prepared max {f['prepared_closure_max']}, at the end {f['prepared_closure_end']}, "
            f"reopens (<= 0.2 after >= 0.3) at {_fmt(f['prepared_reopens_s'], ' s')}; human release at "
            f"{_fmt(f['human_release_s'], ' s')} (inside the episode: {_fmt(f['human_release_in_episode'])})"
        )
        lines.append(
            f"- held: {f['held'] or 'nothing'}; grasp at {_fmt(f['grasp_s'], ' s')} "
            f"({_fmt(f['grasp_force_n'], ' N')}), release at {_fmt(f['release_s'], ' s')} "
            f"({_fmt(f['release_force_n'], ' N')}); peak contact force "
            + ", ".join(f"{p} {v} N" for p, v in f["max_force_n"].items())
        )
        target = f.get("target")
        if target:
            lines.append(
                f"- {target['hand_point']} point to the {target['label']}: closest {target['closest_m']} m "
                f"at {target['closest_s']} s, offset (x, y, z) {target['offset_m']} m; lowest "
                f"{target['hand_point']} z {target['min_z_m']} m (target z {target['point_z_m']} m)"
            )
        for joint, v in f.get("joints", {}).items():
            lines.append(f"- {joint}: {v['start']} -> {v['end']} rad (min {v['min']}, max {v['max']})")
        lines += ["", f"![{f['task']} {f['session']}]({image})"]
    return "\n".join(lines) + "\n"


def check_against(facts: Sequence[dict[str, Any]], rollouts: Path) -> None:
    """The re-run reproduces the evaluation's rollouts (success and score per session)."""
    import pyarrow.parquet as pq

    rows = {r["session_id"].split(" ")[0]: r for r in pq.read_table(rollouts).to_pylist()}
    for f in facts:
        r = rows.get(f["session"])
        if r is None or bool(r["success"]) != f["success"] or round(float(r["score"]), 3) != f["score"]:
            raise MotionTransError(
                f"replay-report: the re-run of {f['session']} ({f['success']}, {f['score']}) differs "
                f"from {rollouts} ({None if r is None else (r['success'], r['score'])})"
            )


def replay_report(
    evaluate_config: EvaluateConfig,
    inputs: ReplayInputs,
    out_dir: Path,
    *,
    rollouts: Path | None = None,
    config: ReportConfig = ReportConfig(),
) -> list[dict[str, Any]]:
    """Re-run every replay job of ``evaluate_config``'s tasks, write ``out_dir`` (``report.md``,
    ``summary.json``, one PNG a replay) and return the per-replay facts."""
    c = dataclasses.replace(evaluate_config, policy="replay", record=False, workers=1)
    todo = jobs(c, inputs)
    out_dir.mkdir(parents=True, exist_ok=True)
    for stale in out_dir.glob("*.png"):
        stale.unlink()
    worker = RolloutWorker(c, PolicySpec("replay"), None)
    facts, images = [], []
    try:
        for job in todo:
            run = rerun(worker, job)
            f = analyse(run)
            plot_replay(run, f, out_dir / _name(run), config)
            facts.append(f)
            images.append(_name(run))
    finally:
        worker.close()
    if rollouts is not None:
        check_against(facts, rollouts)
    header = (
        "# Replay failure analysis\n\nGenerated by `motiontrans replay-report` "
        f"({len(facts)} replays of {', '.join(c.tasks)}); every replay re-run with per-tick contacts."
    )
    write_bytes_atomic(out_dir / REPORT_FILE, markdown(facts, images, header).encode())
    write_json_atomic(out_dir / SUMMARY_FILE, {"replays": facts})
    return facts
