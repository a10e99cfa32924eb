"""Stage ``retarget``: ingest sessions -> robot-format trajectories in the camera frame.

For every session folder under the ingest output (``<session_id>/frames.parquet`` + ``facts.json``)
it writes ``<out>/<session_id>/trajectory.parquet`` (``TRAJECTORY_SCHEMA``) and ``facts.json``, the
folder swapped in atomically. Sessions that ingest dropped or rejected (``status != "ok"``) get a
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

from motiontrans.errors import MotionTransError, SessionError
from motiontrans.interim import FACTS_FILE, FRAMES_FILE, TRAJECTORY_FILE
from motiontrans.io import atomic_dir, write_json_atomic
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

__all__ = ["PARAMS_SECTION", "RetargetConfig", "SessionOutcome", "register", "run_retarget"]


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
    return sorted(p for p in ingest_dir.iterdir() if p.is_dir() and (p / FACTS_FILE).is_file())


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


def run_retarget(
    ingest_dir: Path | str,
    calibration: Path | str | None,
    out_dir: Path | str,
    config: RetargetConfig | None = None,
) -> list[SessionOutcome]:
    """Retarget every session of ``ingest_dir`` into ``out_dir`` (see the module docstring).

    ``calibration``: a calibrate-stage JSON (or a directory of them); required for human sessions.
    """
    config = config or RetargetConfig()
    ingest_dir, out_dir = Path(ingest_dir), Path(out_dir)
    calibrations: dict[str, Calibration] = load_calibrations(calibration)
    retargeter: HandRetargeter | None = None
    franka: FrankaKinematics | None = None
    outcomes: list[SessionOutcome] = []
    for sdir in session_dirs(ingest_dir):
        ingest_facts = _read_facts(sdir / FACTS_FILE)
        sid = str(ingest_facts.get("session_id") or sdir.name)
        kind = str(ingest_facts["session_kind"])
        facts = base_facts({**ingest_facts, "session_id": sid}, config)
        status, reason, table = "ok", "", None
        if ingest_facts["status"] != "ok":
            status, reason = str(ingest_facts["status"]), str(ingest_facts.get("reason", ""))
        else:
            try:
                frames = read_frames(sdir / FRAMES_FILE, kind, sid)
                if kind == "human":
                    cal = pick_calibration(
                        calibrations, str(ingest_facts.get("calibration_session_id") or "")
                    )
                    if isinstance(cal, str):
                        status, reason = "rejected", cal
                    elif not cal.passed and not config.allow_failed_calibration:
                        status, reason = (
                            "rejected",
                            f"calibration {cal.session_id!r} did not pass its quality limits",
                        )
                    else:
                        if retargeter is None:
                            retargeter = HandRetargeter(config.method, config.solver)
                            franka = FrankaKinematics()
                        result = retarget_human(frames, cal, config, retargeter, franka)
                        table = result.table
                        facts.update(result.facts)
                elif kind == "robot":
                    if ingest_facts.get("T_base_camera") is None:
                        status, reason = "rejected", "robot session without T_base_camera"
                    else:
                        result = retarget_robot(frames, ingest_facts["T_base_camera"])
                        table = result.table
                        facts.update(result.facts)
                else:
                    status, reason = "rejected", f"unknown session_kind {kind!r}"
            except SessionError as exc:
                status, reason = "rejected", exc.one_line()
            except ValueError as exc:
                status, reason = "rejected", f"{sdir / FRAMES_FILE}: {exc}"
        n = len(table) if table is not None else 0
        facts.update({"status": status, "reason": reason, "n_frames": n})
        _write(out_dir / sdir.name, facts, table if status == "ok" else None)
        outcomes.append(
            SessionOutcome(
                sid,
                kind,
                status,
                reason,
                n,
                float(facts.get("residual_m", {}).get("mean", 0.0)) if status == "ok" else 0.0,
                float(facts.get("unreachable_share", 0.0)) if status == "ok" else 0.0,
            )
        )
    return outcomes


def register(app: typer.Typer) -> None:
    @app.command("retarget")
    def retarget_command(
        ingest_dir: Path = typer.Argument(..., help="Ingest output directory (one folder per session)."),
        out: Path = typer.Option(..., "--out", help="Output directory for the retargeted sessions."),
        calibration: Path | None = typer.Option(
            None,
            "--calibration",
            help="Calibration JSON (or a directory of them); needed for human sessions.",
        ),
        params: Path | None = PARAMS_OPTION,
    ) -> None:
        """Human hands -> Inspire joints + wrist in the camera frame; robot sessions into the same format."""
        try:
            config = stage_config(RetargetConfig, params, PARAMS_SECTION)
            outcomes = run_retarget(ingest_dir, calibration, out, config)
        except MotionTransError as exc:
            raise fail(exc) from None
        for outcome in outcomes:
            typer.echo(outcome.line())
        ok = sum(o.status == "ok" for o in outcomes)
        typer.echo(f"retarget: {ok}/{len(outcomes)} sessions ok")
