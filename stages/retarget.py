"""Stage ``retarget``: ingest sessions -> robot-format trajectories in the camera frame.

For one ingested session folder (``ingest/<id>/frames.parquet`` + ``facts.json``) it writes
``retarget/<id>/trajectory.parquet`` (``TRAJECTORY_SCHEMA``) and ``facts.json``, the folder swapped
in atomically (``run_retarget_batch`` does a folder of sessions with one shared solver,
``run_retarget_bucket`` the episodes of a session bucket, as the bucket pipelines run it).
Sessions that ingest dropped or rejected (``status != "ok"``) get a
facts file with that status copied and no trajectory; a session that fails here (unreadable frames,
no matching calibration, degenerate keypoints) is written as ``rejected`` with a one-line reason and
the batch goes on.

Params section ``retarget`` maps onto :class:`motiontrans.retarget.config.RetargetConfig`.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import typer

from motiontrans.buckets import read_bucket
from motiontrans.errors import MotionTransError, SessionError
from motiontrans.interim import FACTS_FILE, FRAMES_FILE, TRAJECTORY_FILE
from motiontrans.io import atomic_dir, is_temporary, write_json_atomic
from motiontrans.retarget.config import RetargetConfig
from motiontrans.retarget.retargeter import HandRetargeter
from motiontrans.retarget.session import (
    Calibration,
    base_facts,
    load_calibrations,
    pick_calibration,
    read_frames,
    retarget_human,
    retarget_robot,
    write_trajectory,
)
from motiontrans.robots.kinematics import FrankaKinematics
from stages.common import PARAMS_OPTION, fail, stage_config

PARAMS_SECTION = "retarget"
CONFIG_CLASS = RetargetConfig

__all__ = [
    "PARAMS_SECTION",
    "RetargetConfig",
    "SessionOutcome",
    "register",
    "run_retarget",
    "run_retarget_batch",
    "run_retarget_bucket",
]


@dataclass(frozen=True)
class SessionOutcome:
    session_id: str
    session_kind: str
    status: str  # "ok" | "dropped" | "rejected"
    reason: str
    n_frames: int
    residual_mean_m: float
    unreachable_share: float

    def line(self) -> str:
        if self.status != "ok":
            return f"{self.session_id}: {self.status} ({self.reason})"
        extra = f", residual {1000 * self.residual_mean_m:.1f} mm" if self.session_kind == "human" else ""
        share = 100 * self.unreachable_share
        return f"{self.session_id}: ok, {self.n_frames} frames{extra}, unreachable {share:.1f}%"


def session_dirs(ingest_dir: Path) -> list[Path]:
    """Session folders of an ingest output, sorted by name (deterministic order)."""
    if not ingest_dir.is_dir():
        raise SessionError(ingest_dir, "ingest output directory not found", code="missing_input")
    return sorted(
        p for p in ingest_dir.iterdir() if p.is_dir() and not is_temporary(p) and (p / FACTS_FILE).is_file()
    )


def _read_facts(path: Path) -> dict[str, Any]:
    try:
        facts = json.loads(path.read_text())
    except (OSError, ValueError) as exc:
        raise SessionError(path, f"unreadable facts ({exc})", code="bad_facts") from None
    if not isinstance(facts, dict) or "session_kind" not in facts or "status" not in facts:
        raise SessionError(path, "facts lack session_kind/status", code="bad_facts")
    return facts


def _write(out: Path, facts: dict[str, Any], table=None) -> None:
    with atomic_dir(out) as tmp:
        if table is not None:
            write_trajectory(tmp / TRAJECTORY_FILE, table)
        write_json_atomic(tmp / FACTS_FILE, facts)


@dataclass
class _Models:
    """The solver and the arm model, built on first use and shared across a batch's sessions."""

    config: RetargetConfig
    retargeter: HandRetargeter | None = None
    franka: FrankaKinematics | None = None

    def get(self) -> tuple[HandRetargeter, FrankaKinematics]:
        if self.retargeter is None or self.franka is None:
            self.retargeter = HandRetargeter(self.config.method, self.config.solver)
            self.franka = FrankaKinematics()
        return self.retargeter, self.franka


def _retarget_frames(
    sdir: Path, ingest_facts: dict[str, Any], calibrations: dict[str, Calibration], models: _Models
) -> tuple[str, str, Any, dict[str, Any]]:
    """(status, reason, table, extra facts) of one session ingest kept ("ok")."""
    config, kind, sid = models.config, str(ingest_facts["session_kind"]), str(ingest_facts["session_id"])
    frames = read_frames(sdir / FRAMES_FILE, kind, sid)
    if kind == "robot":
        if ingest_facts.get("T_base_camera") is None:
            return "rejected", "robot session without T_base_camera", None, {}
        result = retarget_robot(frames, ingest_facts["T_base_camera"])
        return "ok", "", result.table, result.facts
    if kind != "human":
        return "rejected", f"unknown session_kind {kind!r}", None, {}
    cal = pick_calibration(calibrations, str(ingest_facts.get("calibration_session_id") or ""))
    if isinstance(cal, str):
        return "rejected", cal, None, {}
    if not cal.passed and (cal.vr_to_camera is None or not config.allow_failed_calibration):
        why = f": {cal.failure}" if cal.failure else ""
        return "rejected", f"calibration {cal.session_id!r} did not pass{why}", None, {}
    result = retarget_human(frames, cal, config, *models.get())
    return "ok", "", result.table, result.facts


def _retarget_session(
    sdir: Path, calibrations: dict[str, Calibration], out_dir: Path, models: _Models
) -> SessionOutcome:
    ingest_facts = _read_facts(sdir / FACTS_FILE)
    sid = str(ingest_facts.get("session_id") or sdir.name)
    ingest_facts = {**ingest_facts, "session_id": sid}
    kind = str(ingest_facts["session_kind"])
    facts = base_facts(ingest_facts, models.config)
    status, reason, table = str(ingest_facts["status"]), str(ingest_facts.get("reason", "")), None
    if status == "ok":
        try:
            status, reason, table, extra = _retarget_frames(sdir, ingest_facts, calibrations, models)
            facts.update(extra)
        except SessionError as exc:
            status, reason = "rejected", exc.one_line()
        except ValueError as exc:
            status, reason = "rejected", f"{sdir / FRAMES_FILE}: {exc}"
    n = len(table) if table is not None and status == "ok" else 0
    facts.update({"status": status, "reason": reason, "n_frames": n})
    _write(out_dir, facts, table if status == "ok" else None)
    ok = status == "ok"
    return SessionOutcome(
        sid,
        kind,
        status,
        reason,
        n,
        float(facts.get("residual_m", {}).get("mean", 0.0)) if ok else 0.0,
        float(facts.get("unreachable_share", 0.0)) if ok else 0.0,
    )


def run_retarget(
    session_dir: Path | str,
    calibration: Path | str | None,
    out_dir: Path | str,
    config: RetargetConfig | None = None,
) -> SessionOutcome:
    """Retarget one ingested session (``ingest/<id>``) into ``out_dir`` (``retarget/<id>``).

    ``calibration``: a calibrate-stage JSON (or a directory of them); required for human sessions.
    """
    session_dir = Path(session_dir)
    if not (session_dir / FACTS_FILE).is_file():
        raise SessionError(
            session_dir, "not an ingested session folder (no facts.json)", code="missing_input"
        )
    models = _Models(config or RetargetConfig())
    return _retarget_session(session_dir, load_calibrations(calibration), Path(out_dir), models)


def run_retarget_batch(
    ingest_root: Path | str,
    calibration: Path | str | None,
    out_root: Path | str,
    config: RetargetConfig | None = None,
) -> list[SessionOutcome]:
    """Retarget every session folder of ``ingest_root`` into ``out_root/<id>``, sharing one solver."""
    models = _Models(config or RetargetConfig())
    calibrations = load_calibrations(calibration)
    return [
        _retarget_session(sdir, calibrations, Path(out_root) / sdir.name, models)
        for sdir in session_dirs(Path(ingest_root))
    ]


def run_retarget_bucket(
    manifest: Path | str,
    ingest_root: Path | str,
    calibration_root: Path | str,
    out_root: Path | str,
    config: RetargetConfig | None = None,
) -> list[SessionOutcome]:
    """Retarget the episodes of a bucket (``ingest_root/<id>`` -> ``out_root/<id>``), sharing one
    solver; human sessions read ``calibration_root/<calibration id>.json`` (only those: the files the
    bucket's stage declares)."""
    bucket, _ = read_bucket(manifest)
    episodes = bucket.of_kind("human", "robot")
    calibrations: dict[str, Calibration] = {}
    for cal in sorted({s.calibration for s in episodes if s.kind == "human" and s.calibration}):
        path = Path(calibration_root) / f"{cal}.json"
        if path.is_file():
            calibrations.update(load_calibrations(path))
    models = _Models(config or RetargetConfig())
    return [
        _retarget_session(
            Path(ingest_root) / s.session_id, calibrations, Path(out_root) / s.session_id, models
        )
        for s in episodes
    ]


def register(app: typer.Typer) -> None:
    @app.command("retarget")
    def retarget_command(
        session: Path | None = typer.Argument(None, help="One ingested session folder (ingest/<id>)."),
        out: Path = typer.Option(
            ..., "--out", help="Output folder for this session (retarget/<id>; with --bucket: the bucket's)."
        ),
        bucket: Path | None = typer.Option(
            None,
            "--bucket",
            exists=True,
            dir_okay=False,
            help="A bucket manifest: retarget all its episodes.",
        ),
        ingest: Path | None = typer.Option(
            None, "--ingest", help="With --bucket: the bucket's ingest folder."
        ),
        calibration: Path | None = typer.Option(
            None,
            "--calibration",
            help="Calibration JSON (or a directory of them); needed for human sessions.",
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """Human hands -> Inspire joints + wrist in the camera frame; robot sessions into the same format."""
        if (session is None) == (bucket is None):
            raise typer.BadParameter("give either an ingested session or --bucket")
        try:
            config = stage_config(RetargetConfig, params, PARAMS_SECTION)
            if bucket is not None:
                if ingest is None or calibration is None:
                    raise typer.BadParameter("--bucket needs --ingest and --calibration (folders)")
                outcomes = run_retarget_bucket(bucket, ingest, calibration, out, config)
            else:
                assert session is not None
                outcomes = [run_retarget(session, calibration, out, config)]
        except MotionTransError as exc:
            raise fail(exc) from None
        for outcome in outcomes:
            typer.echo(outcome.line())
