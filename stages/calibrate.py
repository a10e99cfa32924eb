"""Stage ``calibrate`` (per calibration session, run per bucket of sessions): MCAP -> calibration JSON
with vr_to_camera.

Params section ``calibrate`` maps onto :class:`motiontrans.calibration.CalibrationConfig`.
"""

from __future__ import annotations

from pathlib import Path

import typer

from motiontrans.buckets import read_bucket
from motiontrans.calibration import CalibrationConfig, CalibrationResult, calibrate, write_calibration
from motiontrans.errors import MotionTransError, SessionError
from motiontrans.io import write_json_atomic
from stages.common import PARAMS_OPTION, fail, stage_config

PARAMS_SECTION = "calibrate"
CONFIG_CLASS = CalibrationConfig


def run_calibrate(
    session_path: Path | str, out_path: Path | str, config: CalibrationConfig | None = None
) -> CalibrationResult:
    """Calibrate one session and write the result atomically to ``out_path``."""
    result = calibrate(session_path, config or CalibrationConfig())
    write_calibration(out_path, result)
    return result


def write_failure_record(out_path: Path | str, session_path: Path | str, error: SessionError) -> None:
    """The calibration JSON of a session that could not be calibrated at all: no transform."""
    write_json_atomic(
        out_path,
        {
            "session_id": error.session_id or Path(session_path).stem,
            "source": Path(session_path).name,
            "passed": False,
            "vr_to_camera": None,
            "failures": [error.one_line()],
            "error_code": error.code,
        },
    )


def summary_line(result: CalibrationResult) -> str:
    verdict = "passed" if result.passed else "FAILED (" + "; ".join(result.failures) + ")"
    return (
        f"{result.session_id}: {verdict}; {result.frames_used}/{result.frames_total} frames, "
        f"reprojection {result.reprojection_error_px:.3f} px, spread {result.spread_mm:.2f} mm "
        f"/ {result.spread_deg:.3f} deg"
    )


def calibrate_or_record(session_path: Path, out_path: Path, config: CalibrationConfig) -> str:
    """Calibrate one session; one that cannot be calibrated gets a failure record. The log line."""
    try:
        result = run_calibrate(session_path, out_path, config)
    except SessionError as exc:
        write_failure_record(out_path, session_path, exc)
        return f"{exc.session_id or session_path.stem}: FAILED ({exc.one_line()}) -> {out_path}"
    return f"{summary_line(result)} -> {out_path}"


def run_calibrate_bucket(manifest: Path, out_root: Path, config: CalibrationConfig) -> list[str]:
    """Calibrate every calibration session of a bucket into ``out_root/<id>.json`` in one process,
    recording the failures (the human sessions that need one are then rejected with the reason)."""
    bucket, files = read_bucket(manifest)
    return [
        calibrate_or_record(files[s.session_id], Path(out_root) / f"{s.session_id}.json", config)
        for s in bucket.of_kind("calibration")
    ]


def register(app: typer.Typer) -> None:
    @app.command("calibrate")
    def calibrate_command(
        session: Path | None = typer.Argument(None, help="Calibration session (.mcap)."),
        out: Path = typer.Option(
            ..., "--out", help="Calibration JSON to write (with --bucket: the folder to write them in)."
        ),
        bucket: Path | None = typer.Option(
            None,
            "--bucket",
            exists=True,
            dir_okay=False,
            help="A bucket manifest: calibrate all its calibration sessions (failures recorded).",
        ),
        params: Path | None = PARAMS_OPTION,
        strict: bool = typer.Option(False, "--strict", help="Exit 1 when the result misses its limits."),
        record_failure: bool = typer.Option(
            False,
            "--record-failure",
            help="When the session cannot be calibrated, write a failure record (passed: false) and exit 0, "
            "so a DAG goes on and the human sessions that need it are rejected with the reason.",
        ),
    ) -> None:
        """VR headset -> camera calibration (ChArUco + anchor): writes vr_to_camera and its quality.

        Exit 0 with a written result (``passed`` true or false), 1 with ``--strict`` when the
        result misses its limits, 2 (one line on stderr, nothing written) when the session cannot
        be calibrated or the params are wrong.
        """
        if (session is None) == (bucket is None):
            raise typer.BadParameter("give either a calibration session or --bucket")
        if bucket is not None:
            try:
                lines = run_calibrate_bucket(
                    bucket, out, stage_config(CalibrationConfig, params, PARAMS_SECTION)
                )
            except MotionTransError as exc:
                raise fail(exc) from exc
            for line in lines:
                typer.echo(line)
            return
        assert session is not None
        try:
            result = run_calibrate(session, out, stage_config(CalibrationConfig, params, PARAMS_SECTION))
        except SessionError as exc:
            if not record_failure:
                raise fail(exc) from exc
            write_failure_record(out, session, exc)
            typer.echo(f"{exc.session_id or session.stem}: FAILED ({exc.one_line()}) -> {out}", err=True)
            return
        except MotionTransError as exc:
            raise fail(exc) from exc
        typer.echo(f"{summary_line(result)} -> {out}")
        if strict and not result.passed:
            raise typer.Exit(code=1)
