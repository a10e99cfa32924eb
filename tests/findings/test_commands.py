"""``findings-queue --dry-run`` and ``findings-table`` as commands."""

from __future__ import annotations

from pathlib import Path

import typer
import yaml
from typer.testing import CliRunner

from commands import findings_queue, findings_table
from motiontrans.findings.experiments import PAPER_SIM, experiment, queue_command, shell_line
from motiontrans.findings.results import PAGE_BEGIN, PAGE_END
from tests.findings.factories import write_set
from tests.findings.test_results import figures


def _app() -> typer.Typer:
    """The two commands alone (commands.cli would import every stage: torch, mujoco)."""
    app = typer.Typer()
    app.callback()(lambda: None)  # a command group, as in commands.cli
    findings_queue.register(app)
    findings_table.register(app)
    return app


def test_queue_dry_run_prints_the_commands(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    baseline = yaml.safe_load((Path(__file__).parents[2] / "params.yaml").read_text())
    baseline["synth"].update({k.split(".")[1]: v for k, v in PAPER_SIM.data})
    baseline["loader"]["exclude_robot_tasks"] = []  # a key the lead adds to params.yaml
    params.write_text(yaml.safe_dump(baseline))
    args = ["findings-queue", "--dry-run", "--rows", "bucket-h,bucket-all", "--seeds", "0,1", "--params"]
    result = CliRunner().invoke(_app(), [*args, str(params)])
    assert result.exit_code == 0, result.output
    expected = [
        shell_line(queue_command(experiment(name), seed))
        for seed in (0, 1)
        for name in ("zero-shot", "bucket-h")
    ]
    assert result.stdout.splitlines() == expected and result.stderr == ""


def test_queue_refuses_a_baseline_without_the_preset(tmp_path: Path) -> None:
    params = tmp_path / "params.yaml"
    params.write_text("synth: {episodes: 2}\n")
    result = CliRunner().invoke(_app(), ["findings-queue", "--params", str(params), "--repo", str(tmp_path)])
    assert result.exit_code == 2 and "not a paper-sim baseline (synth.tasks is not set" in result.stderr
    assert result.stdout == ""


def test_table_command_writes_the_table_or_names_the_missing_run(tmp_path: Path) -> None:
    runs = write_set(tmp_path / "runs", figures)
    out, plot = tmp_path / "results.md", tmp_path / "results.png"
    result = CliRunner().invoke(
        _app(), ["findings-table", "--from-dir", str(runs), "--out", str(out), "--plot", str(plot)]
    )
    assert result.exit_code == 0, result.output
    assert out.read_text() == result.stdout and plot.read_bytes()[:4] == b"\x89PNG"
    (runs / "scratch-20-s2/data/evaluate/finetuned/metrics.json").unlink()
    failed = CliRunner().invoke(_app(), ["findings-table", "--from-dir", str(runs), "--out", str(out)])
    assert failed.exit_code == 2
    assert failed.stderr.strip().splitlines() == [
        "error: findings-table: experiment scratch-20-s2 has no data/evaluate/finetuned/metrics.json "
        "(not run, failed, or named otherwise)"
    ]


def test_save_dir_copies_the_metrics_so_the_table_rebuilds_from_them(tmp_path: Path) -> None:
    runs = write_set(tmp_path / "runs", figures)
    saved, first, second = tmp_path / "saved", tmp_path / "a.md", tmp_path / "b.md"
    base = ["findings-table", "--no-plot", "--rows", "bucket-h,bucket-pad"]
    result = CliRunner().invoke(
        _app(), [*base, "--from-dir", str(runs), "--out", str(first), "--save-dir", str(saved)]
    )
    assert result.exit_code == 0, result.output
    copied = sorted(p.relative_to(saved).as_posix() for p in saved.rglob("*.json"))
    metrics = "data/evaluate/default/metrics.json"
    assert copied == [f"bucket-{k}-s{s}/{metrics}" for k in ("h", "pad") for s in (0, 1, 2)]
    again = CliRunner().invoke(_app(), [*base, "--from-dir", str(saved), "--out", str(second)])
    assert again.exit_code == 0, again.output
    assert second.read_text() == first.read_text()


def test_page_block_is_replaced_between_its_markers(tmp_path: Path) -> None:
    runs = write_set(tmp_path / "runs", figures)
    page = tmp_path / "paper-sim.md"
    page.write_text(f"# Findings\n\nbefore\n{PAGE_BEGIN}\nold table\n{PAGE_END}\nafter\n")
    args = ["findings-table", "--no-plot", "--rows", "bucket-h", "--from-dir", str(runs)]
    result = CliRunner().invoke(_app(), [*args, "--out", str(tmp_path / "r.md"), "--page", str(page)])
    assert result.exit_code == 0, result.output
    text = page.read_text()
    assert text.startswith("# Findings\n\nbefore\n") and text.endswith(f"{PAGE_END}\nafter\n")
    assert "old table" not in text and "\n## Findings in simulation\n" in text
    assert "\n### Claims\n" in text and "| 3 | H-bucket |" in text
    page.write_text("no block\n")
    failed = CliRunner().invoke(_app(), [*args, "--out", str(tmp_path / "r.md"), "--page", str(page)])
    assert failed.exit_code == 2 and "no findings-table block" in failed.stderr
