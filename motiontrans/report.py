"""The data-quality report written by every rebuild (stage ``report``).

Per session: the ingest facts (drops, repairs, trims, sync skew), the calibration error of its
calibration session, the retargeting residual and the unreachable share; for human sessions with a
simulator ground-truth sidecar (``<source_file>.truth.json`` under the ``truth_dir``), the palm roll of
the hand base built from the tracked keypoints against the true palm, before and after the retarget
stage's hand alignment (``motiontrans.retarget.alignment``); sessions without truth leave it
empty. Per dataset: episode counts per task and embodiment, and the human vs robot wrist-position
coverage in the camera frame (the workspace mismatch the paper discusses), as pictures. Output folder::

    report.md        the report, linking the pictures
    metrics.json     dataset-level figures (``dvc metrics show``)
    sessions.csv     one row per session (``dvc plots`` / spreadsheets)
    episodes_per_task.png, wrist_coverage.png, quality.png
"""

from __future__ import annotations

import csv
import io
import json
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow.parquet as pq

from motiontrans import interim
from motiontrans.buckets import session_folders
from motiontrans.dataset import schema as D
from motiontrans.io import atomic_dir, is_temporary, write_json_atomic
from motiontrans.retarget import alignment as A

SESSION_COLUMNS: tuple[str, ...] = (
    "session_id",
    "kind",
    "task",
    "status",
    "frames",
    "dropout_gaps",
    "repaired_gaps",
    "trimmed_frames",
    "sync_skew_ms_max",
    "calibration",
    "calibration_error_px",
    "retarget_residual_mean",
    "unreachable_share",
    "palm_roll_deg",
    "palm_roll_aligned_deg",
    "reason",
)
TRUTH_SUFFIX = ".truth.json"  # the simulator's ground-truth sidecar of a raw session


@dataclass(frozen=True)
class ReportConfig:
    """Params section ``report``."""

    max_points: int = 20000  # wrist samples drawn per embodiment in the coverage plot
    dpi: int = 110


def _json(path: Path) -> dict[str, Any] | None:
    return json.loads(path.read_text()) if path.exists() else None


def _human_residual(facts: dict[str, Any], retarget: dict[str, Any]) -> float | str:
    """Mean fingertip-vector residual (m) of a retargeted human session; "" otherwise."""
    if facts.get("session_kind") != "human" or "residual_m" not in retarget:
        return ""
    return float(retarget["residual_m"]["mean"])


def palm_roll_deg(
    frames: dict[str, list[Any]], truth: dict[str, Any], alignment: Any
) -> tuple[float, float] | None:
    """Mean signed palm roll (deg) of one human session before and after ``alignment`` (3x3): the
    hand base from the tracked keypoints (ingest ``frames``, VR world) against the true palm (the
    truth sidecar's OpenXR wrist rotations, matched on the camera frame time), over the frames that
    were tracked (interpolated dropouts left out). Negative: rolled towards the little finger.
    ``None`` when the truth does not cover a right hand on these frames."""
    if truth.get("hand", "right") != "right":
        return None
    by_time = {int(t): i for i, t in enumerate(truth.get("frames", {}).get("image_t_ns", []))}
    rows = [
        i
        for i, (t, repaired) in enumerate(zip(frames["t_ns"], frames["hand_repaired"], strict=True))
        if not repaired and int(t) in by_time
    ]
    if not rows:
        return None
    keypoints = np.asarray([frames["hand_positions"][i] for i in rows], dtype=np.float64).reshape(-1, 26, 3)
    T_wrist = np.asarray(truth["frames"]["T_vr_wrist"], dtype=np.float64)
    R_true = A.true_hand_base_rotation(T_wrist[[by_time[int(frames["t_ns"][i])] for i in rows], :3, :3])
    R_kp = A.keypoint_hand_base_rotation(keypoints)
    before, _ = A.palm_roll(R_kp, R_true)
    after, _ = A.palm_roll(R_kp @ np.asarray(alignment, dtype=np.float64), R_true)
    return float(np.degrees(before.mean())), float(np.degrees(after.mean()))


def truth_files(truth_dir: Path | None) -> dict[str, Path]:
    """The simulator truth sidecars anywhere under ``truth_dir``, by the raw file name they belong
    to (``x.mcap`` for ``x.mcap.truth.json``); empty without a folder."""
    if truth_dir is None or not Path(truth_dir).is_dir():
        return {}
    found = sorted(Path(truth_dir).rglob(f"*{TRUTH_SUFFIX}"))
    return {p.name[: -len(TRUTH_SUFFIX)]: p for p in found if not is_temporary(p)}


def _session_palm_roll(
    session_dir: Path, facts: dict[str, Any], retarget: dict[str, Any], truths: dict[str, Path]
) -> tuple[float | str, float | str]:
    """The report's palm-roll columns of one session ("" where there is no ground truth)."""
    source = str(facts.get("source_file", ""))
    if source not in truths or facts.get("session_kind") != "human" or facts.get("status", "ok") != "ok":
        return "", ""
    truth = _json(truths[source])
    frames_path = session_dir / interim.FRAMES_FILE
    if truth is None or truth.get("session_id") != facts.get("session_id") or not frames_path.exists():
        return "", ""
    frames = pq.read_table(frames_path, columns=["t_ns", "hand_positions", "hand_repaired"]).to_pydict()
    # The rotation the retarget stage applied (identity for outputs written before it had one).
    alignment = retarget.get("hand_alignment", np.eye(3).tolist())
    rolls = palm_roll_deg(frames, truth, alignment)
    return ("", "") if rolls is None else rolls


def collect_sessions(
    ingest_dir: Path,
    retarget_dir: Path,
    calibration_dir: Path,
    skipped: Sequence[dict[str, str]] = (),
    truth_dir: Path | None = None,
) -> list[dict[str, Any]]:
    """One row per ingested session (sorted by id), joined with its calibration and retargeting
    (and, where ``truth_dir`` holds its simulator truth at any depth, its palm roll).

    ``skipped``: the dataset's ``skipped_sessions``; a session listed there gets the status and reason
    of the stage that set it aside, also when that is prepare (a frame that does not decode), whose
    verdict the ingest and retarget facts do not show.
    """
    later = {s["session_id"]: s for s in skipped}
    calibrations = {
        p.stem: _json(p) for p in sorted(Path(calibration_dir).glob("*.json")) if not is_temporary(p)
    }
    truths = truth_files(truth_dir)
    rows = []
    retarget_folders = (
        session_folders(retarget_dir, interim.FACTS_FILE) if Path(retarget_dir).is_dir() else {}
    )
    for name, folder in session_folders(ingest_dir, interim.FACTS_FILE).items():
        facts_path = folder / interim.FACTS_FILE
        facts = _json(facts_path) or {}
        counts = facts.get("counts", {})
        session_id = facts.get("session_id", name)
        retarget_folder = retarget_folders.get(name)
        retarget = (_json(retarget_folder / interim.FACTS_FILE) if retarget_folder else None) or {}
        calibration_id = facts.get("calibration_session_id", "")
        calibration = calibrations.get(calibration_id) or {}
        roll, roll_aligned = _session_palm_roll(facts_path.parent, facts, retarget, truths)
        rows.append(
            {
                "session_id": session_id,
                "kind": facts.get("session_kind", ""),
                "task": facts.get("task_name", ""),
                "status": facts.get("status", "")
                if retarget.get("status", "ok") == "ok"
                else retarget["status"],
                "frames": facts.get("n_frames", 0),
                "dropout_gaps": counts.get("dropout_gaps", 0),
                "repaired_gaps": counts.get("repaired_gaps", 0),
                "trimmed_frames": counts.get("trimmed_static_start_frames", 0),
                "sync_skew_ms_max": counts.get("sync_skew_ms_max", 0.0),
                "calibration": calibration_id,
                "calibration_error_px": calibration.get("reprojection_error_px", ""),
                "retarget_residual_mean": _human_residual(facts, retarget),
                "unreachable_share": retarget.get("unreachable_share", ""),
                "palm_roll_deg": roll,
                "palm_roll_aligned_deg": roll_aligned,
                "reason": facts.get("reason", "") or retarget.get("reason", ""),
            }
        )
        if session_id in later:  # the last stage to set it aside has the last word
            stage_status = later[session_id]["status"]  # "<stage>: <status>", e.g. "prepare: rejected"
            rows[-1].update(status=stage_status.split(": ")[-1], reason=later[session_id]["reason"])
    return rows


def _fmt(value: Any) -> str:
    if isinstance(value, float):
        return f"{value:.4g}"
    return str(value)


def _markdown_table(rows: list[dict[str, Any]], columns: tuple[str, ...]) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(_fmt(row.get(c, "")).replace("|", "/") for c in columns) + " |")
    return "\n".join(lines)


def _savefig(fig: Any, path: Path, dpi: int) -> None:
    # No software/date metadata: the same data gives the same bytes.
    fig.savefig(path, dpi=dpi, metadata={"Software": None}, bbox_inches="tight")


def _plot_episode_counts(episodes: Any, path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    counts = Counter(zip(episodes["task_name"], episodes["embodiment"], strict=True))
    tasks = sorted({t for t, _ in counts})
    fig, ax = plt.subplots(figsize=(max(4.0, 0.6 * len(tasks) + 2), 3.2))
    x = np.arange(len(tasks))
    for offset, (embodiment, color) in enumerate((("human", "#d9822b"), ("robot", "#2b6cd9"))):
        values = [counts.get((t, embodiment), 0) for t in tasks]
        ax.bar(x + (offset - 0.5) * 0.4, values, width=0.4, label=embodiment, color=color)
    ax.set_xticks(x, tasks, rotation=45, ha="right")
    ax.set_ylabel("episodes")
    ax.set_title("Episodes per task and embodiment")
    ax.legend()
    _savefig(fig, path, dpi)
    plt.close(fig)


def _plot_coverage(frames: Any, path: Path, max_points: int, dpi: int) -> dict[str, Any]:
    """Wrist positions in the camera frame, human vs robot: top view (x-z) and image view (x-y)."""
    import matplotlib.pyplot as plt

    embodiment = np.asarray(frames["embodiment"])
    positions = np.asarray(frames["wrist_position"].to_pylist(), dtype=np.float64).reshape(-1, 3)
    fig, axes = plt.subplots(1, 2, figsize=(9, 4))
    stats: dict[str, Any] = {}
    rng = np.random.default_rng(0)
    for name, color in (("robot", "#2b6cd9"), ("human", "#d9822b")):
        pts = positions[embodiment == name]
        if len(pts) == 0:
            continue
        stats[name] = {
            "mean": pts.mean(0).round(4).tolist(),
            "min": pts.min(0).round(4).tolist(),
            "max": pts.max(0).round(4).tolist(),
            "frames": len(pts),
        }
        if len(pts) > max_points:
            pts = pts[np.sort(rng.choice(len(pts), max_points, replace=False))]
        axes[0].scatter(pts[:, 0], pts[:, 2], s=2, alpha=0.3, color=color, label=name)
        axes[1].scatter(pts[:, 0], pts[:, 1], s=2, alpha=0.3, color=color, label=name)
    axes[0].set(xlabel="x (m, right)", ylabel="z (m, forward)", title="Wrist coverage, top view")
    axes[1].set(xlabel="x (m, right)", ylabel="y (m, down)", title="Wrist coverage, camera view")
    axes[1].invert_yaxis()
    for ax in axes:
        ax.legend(markerscale=4)
        ax.set_aspect("equal", adjustable="datalim")
    if "human" in stats and "robot" in stats:
        lo, hi = np.array(stats["robot"]["min"]), np.array(stats["robot"]["max"])
        human = positions[embodiment == "human"]
        inside = np.all((human >= lo) & (human <= hi), axis=1)
        stats["human_inside_robot_box"] = round(float(inside.mean()), 4)
    _savefig(fig, path, dpi)
    plt.close(fig)
    return stats


def _plot_quality(rows: list[dict[str, Any]], path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(1, 3, figsize=(11, 3.2))
    statuses = Counter(r["status"] for r in rows)
    axes[0].bar(list(statuses), list(statuses.values()), color="#777777")
    axes[0].set_title("Sessions by status")
    residuals = [r["retarget_residual_mean"] for r in rows if isinstance(r["retarget_residual_mean"], float)]
    human_res = [
        r["retarget_residual_mean"]
        for r in rows
        if r["kind"] == "human" and isinstance(r["retarget_residual_mean"], float)
    ]
    axes[1].hist(human_res or residuals or [0.0], bins=20, color="#d9822b")
    axes[1].set_title("Retarget residual (human), per session")
    unreachable = [r["unreachable_share"] for r in rows if isinstance(r["unreachable_share"], float)]
    axes[2].hist(unreachable or [0.0], bins=20, range=(0, 1), color="#2b6cd9")
    axes[2].set_title("Unreachable share, per session")
    _savefig(fig, path, dpi)
    plt.close(fig)


def build_report(
    ingest_dir: Path,
    retarget_dir: Path,
    calibration_dir: Path,
    dataset_dir: Path,
    out_dir: Path,
    config: ReportConfig,
    truth_dir: Path | None = None,
) -> dict[str, Any]:
    """Write the report folder atomically; return the dataset metrics. ``truth_dir``: where the raw
    sessions' simulator truth sidecars are (the palm roll is reported where they exist)."""
    import matplotlib

    matplotlib.use("Agg")
    info = _json(Path(dataset_dir) / D.INFO_FILE) or {}
    rows = collect_sessions(
        ingest_dir, retarget_dir, calibration_dir, info.get("skipped_sessions", ()), truth_dir
    )
    episodes = pq.read_table(Path(dataset_dir) / D.EPISODES_FILE).to_pydict()
    frames = pq.read_table(Path(dataset_dir) / D.FRAMES_FILE, columns=["embodiment", "wrist_position"])
    with atomic_dir(out_dir) as tmp:
        _plot_episode_counts(episodes, tmp / "episodes_per_task.png", config.dpi)
        coverage = _plot_coverage(
            frames.to_pydict() | {"wrist_position": frames["wrist_position"]},
            tmp / "wrist_coverage.png",
            config.max_points,
            config.dpi,
        )
        _plot_quality(rows, tmp / "quality.png", config.dpi)
        metrics = _metrics(rows, episodes, coverage)
        write_json_atomic(tmp / "metrics.json", metrics)
        (tmp / "sessions.csv").write_text(_csv(rows))
        (tmp / "report.md").write_text(_markdown(rows, metrics))
    return metrics


def _metrics(
    rows: list[dict[str, Any]], episodes: dict[str, list[Any]], coverage: dict[str, Any]
) -> dict[str, Any]:
    by_status = Counter(r["status"] for r in rows)
    per_task = Counter(f"{t}/{e}" for t, e in zip(episodes["task_name"], episodes["embodiment"], strict=True))
    calib = [r["calibration_error_px"] for r in rows if isinstance(r["calibration_error_px"], float)]
    rolls = [
        (r["palm_roll_deg"], r["palm_roll_aligned_deg"])
        for r in rows
        if isinstance(r["palm_roll_deg"], float)
    ]
    return {
        "sessions": len(rows),
        "sessions_by_status": dict(sorted(by_status.items())),
        "episodes": len(episodes["episode_index"]),
        "episodes_per_task": dict(sorted(per_task.items())),
        "frames": int(sum(episodes["length"])),
        "repaired_gaps": int(sum(r["repaired_gaps"] for r in rows)),
        "calibration_error_px_mean": round(float(np.mean(calib)), 4) if calib else None,
        "palm_roll": _roll_summary(rolls),
        "wrist_coverage": coverage,
    }


def _roll_summary(rolls: list[tuple[float, float]]) -> dict[str, Any] | None:
    """Palm roll (deg) over the sessions with ground truth: mean of the session means and range."""
    if not rolls:
        return None
    before, after = np.array(rolls).T
    return {
        "sessions": len(rolls),
        "before_deg_mean": round(float(before.mean()), 3),
        "before_deg_range": [round(float(before.min()), 3), round(float(before.max()), 3)],
        "aligned_deg_mean": round(float(after.mean()), 3),
        "aligned_deg_range": [round(float(after.min()), 3), round(float(after.max()), 3)],
    }


def _csv(rows: list[dict[str, Any]]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=list(SESSION_COLUMNS), lineterminator="\n")
    writer.writeheader()
    for row in rows:
        writer.writerow({k: _fmt(row.get(k, "")) for k in SESSION_COLUMNS})
    return buffer.getvalue()


def _roll_text(roll: dict[str, Any] | None) -> str:
    if roll is None:
        return "No session has ground truth (simulator sidecars): the palm roll is not measured."
    return (
        f"Over {roll['sessions']} human sessions with simulator ground truth, the hand base built from "
        f"the tracked keypoints is rolled about the finger axis by {roll['before_deg_mean']} deg on "
        f"average (sessions {roll['before_deg_range'][0]} .. {roll['before_deg_range'][1]}; negative: "
        f"towards the little finger); after the retarget hand alignment by {roll['aligned_deg_mean']} "
        f"deg ({roll['aligned_deg_range'][0]} .. {roll['aligned_deg_range'][1]}). Per session: the "
        "`palm_roll_deg` and `palm_roll_aligned_deg` columns below."
    )


def _markdown(rows: list[dict[str, Any]], metrics: dict[str, Any]) -> str:
    status = ", ".join(f"{n} {s}" for s, n in metrics["sessions_by_status"].items())
    coverage = metrics["wrist_coverage"]
    inside = coverage.get("human_inside_robot_box")
    parts = [
        "# Data-quality report",
        "",
        f"{metrics['sessions']} sessions ({status}); {metrics['episodes']} episodes, "
        f"{metrics['frames']} frames at the policy rate; {metrics['repaired_gaps']} dropouts repaired.",
        "",
        "## Episodes per task and embodiment",
        "",
        "![episodes per task](episodes_per_task.png)",
        "",
        "## Wrist coverage in the camera frame (human vs robot)",
        "",
        "![wrist coverage](wrist_coverage.png)",
        "",
        f"Share of human wrist positions inside the robot data's bounding box: {inside}."
        if inside is not None
        else "Only one embodiment present: no coverage comparison.",
        "",
        "## Palm roll (human hand base vs the true palm)",
        "",
        _roll_text(metrics.get("palm_roll")),
        "",
        "## Session quality",
        "",
        "![quality](quality.png)",
        "",
        _markdown_table(rows, SESSION_COLUMNS),
        "",
    ]
    return "\n".join(parts)
