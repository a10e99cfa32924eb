"""The findings table from synthetic metrics files: exact figures, verdicts, the missing run."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from motiontrans.findings.experiments import ROWS, row
from motiontrans.findings.results import (
    MissingExperimentError,
    build_findings,
    directory_source,
    exp_show_metrics,
)
from motiontrans.findings.stats import Estimate, fisher_greater
from tests.findings.factories import write_set

D = 1 / 16  # per-seed spread: seeds 0, 1, 2 sit at base - D, base, base + D
# experiment -> (sr, score, spread) on every task; multiples of 1/16, so every sum is exact
BASE = {
    "zero-shot": (0.5, 0.625, D),
    "human-only": (0.0, 0.125, 0.0),
    "abs-pose": (0.25, 0.375, D),
    "ed-norm": (0.5, 0.5, D),
    "no-slowdown": (0.375, 0.5, D),
    "bucket-h": (0.0, 0.0, 0.0),
    "bucket-pad": (0.0625, 0.25, D),
    "bucket-platform": (0.25, 0.5, D),
    "bucket-pad-platform": (0.4375, 0.625, D),
    "bucket-pp": (0.625, 0.75, D),
    "few-shot-5": (0.5, 0.625, D),
    "scratch-5": (0.125, 0.25, D),
    "few-shot-20": (0.625, 0.75, D),
    "scratch-20": (0.5, 0.625, D),
    "robot-only": (0.875, 0.875, D),
}
SPECIAL = {  # (experiment, task) -> (sr, score, spread)
    ("zero-shot", "bread_bucket"): (0.8125, 0.875, D),
    **{("zero-shot", t): (0.75, 0.75, D) for t in ("bread_pad", "bread_platform", "mango_bowl")},
    **{("zero-shot", t): (0.75, 0.75, D) for t in ("capybara_ppad", "press_mouse", "push_cube")},
}
SE = math.sqrt(1 / 768)  # D / sqrt(3): s = D over 3 seeds


def figures(name: str, seed: int, task: str) -> tuple[float, float]:
    sr, score, spread = SPECIAL.get((name, task), BASE[name])
    return sr + (seed - 1) * spread, score + (seed - 1) * spread


@pytest.fixture(scope="module")
def metrics_dir(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return write_set(tmp_path_factory.mktemp("runs"), figures)


def test_rows_have_exact_means_standard_errors_and_rollouts(metrics_dir: Path) -> None:
    findings = build_findings(directory_source(metrics_dir))
    by_key = {r.row.key: r for r in findings.results}
    zero = by_key["zero-shot"]  # human mean: (0.8125 + 4 x 0.5) / 5, (0.875 + 4 x 0.625) / 5
    assert (zero.sr, zero.score, zero.rollouts) == (Estimate(0.5625, SE, 3), Estimate(0.675, SE, 3), 150)
    assert by_key["bucket-all"].sr == Estimate(0.8125, SE, 3) and by_key["bucket-all"].rollouts == 30
    assert by_key["cotrained-robot"].sr == Estimate(0.75, SE, 3) and by_key["cotrained-robot"].rollouts == 180
    assert by_key["human-only"].sr == Estimate(0.0, 0.0, 3)
    line = (
        "| 1 | cotrained, human tasks (MotionTrans-DP) | 0.492 | 23.1% "
        "| 0.675 ± 0.036 | 56.2% ± 3.6% | - | 3 | 150 |"
    )
    assert line in findings.markdown.splitlines()
    pad = by_key["bucket-pad"]  # seeds' release heights 10, 11, 12 cm over 10, 9, 8 releases
    assert pad.release_height is not None and (pad.release_height.mean, pad.releases) == (0.11, 27)
    assert pad.release_height.se == pytest.approx(0.01 / math.sqrt(3), rel=1e-12)  # 0.1, 0.11 not exact
    assert by_key["bucket-all"].release_height is None  # the zero-shot run's metrics carry none
    assert "| 11.0 ± 0.6 (27) | 3 | 30 |" in next(
        line for line in findings.markdown.splitlines() if "| H-bucket + R-pad |" in line
    )


def test_claims_follow_the_error_bars(metrics_dir: Path) -> None:
    verdicts = {v.claim: v for v in build_findings(directory_source(metrics_dir)).verdicts}
    assert {k: v.verdict for k, v in verdicts.items()} == {
        1: "reproduced",
        2: "inconclusive",  # ed-norm SR 0.5 +- 0.036 overlaps 0.5625 +- 0.036
        3: "reproduced",
        4: "reproduced",
        5: "not reproduced",  # robot-only 0.875 +- 0.036 beyond cotrained 0.75 +- 0.036
    }
    gap = verdicts[4].comparisons[2]  # (few-shot-5 - scratch-5) > (few-shot-20 - scratch-20), SR
    assert (gap.higher, gap.lower, gap.outcome) == (
        Estimate(0.375, math.sqrt(2 / 768), 3),
        Estimate(0.125, math.sqrt(2 / 768), 3),
        "holds",
    )
    md = build_findings(directory_source(metrics_dir)).markdown
    assert "SR zero-shot 56.2% ± 3.6% > ed-norm 50.0% ± 3.6%: overlaps" in md
    assert "SR (few-shot-5 - scratch-5) 37.5% ± 5.1% > (few-shot-20 - scratch-20) 12.5% ± 5.1%: holds" in md


def test_a_missing_experiment_is_named(tmp_path: Path) -> None:
    root = write_set(tmp_path, figures, skip="ed-norm-s1")
    with pytest.raises(MissingExperimentError) as info:
        build_findings(directory_source(root))
    assert str(info.value) == (
        "findings-table: experiment ed-norm-s1 has no data/evaluate/default/metrics.json "
        "(not run, failed, or named otherwise)"
    )
    subset = build_findings(directory_source(root), rows=(row("zero-shot"), row("human-only")))
    assert [v.claim for v in subset.verdicts] == [1] and len(ROWS) > 2


def test_dvc_exp_show_json_is_read_by_experiment_name() -> None:
    metrics = {"tasks": {}}
    document = [
        {
            "rev": "workspace",
            "name": None,
            "data": {"metrics": {"data/evaluate/default/metrics.json": {"data": {"tasks": {"x": 1}}}}},
            "experiments": None,
        },
        {
            "rev": "abc123",
            "name": "main",
            "data": {"metrics": {}},
            "experiments": [
                {
                    "name": "zero-shot-s0",
                    "revs": [
                        {
                            "rev": "def456",
                            "name": "zero-shot-s0",
                            "data": {"metrics": {"data/evaluate/default/metrics.json": {"data": metrics}}},
                        }
                    ],
                },
                {"name": "failed-s0", "revs": [{"rev": "0", "name": "failed-s0", "error": {"msg": "x"}}]},
            ],
        },
    ]
    assert exp_show_metrics(document) == {"zero-shot-s0": {"data/evaluate/default/metrics.json": metrics}}


def test_single_row_sr_comparisons_carry_the_pooled_rollout_check(tmp_path: Path) -> None:
    def one_in_ten_robot_only(name: str, seed: int, task: str) -> tuple[float, float]:
        return (0.1, 0.2) if name == "robot-only" else (0.0, 0.1)

    root = write_set(tmp_path, one_in_ten_robot_only)
    md = build_findings(directory_source(root), rows=(row("cotrained-robot"), row("robot-only"))).markdown
    p = fisher_greater(18, 180, 0, 180)  # the claim breaks if robot-only is higher: test that side
    assert f"(pooled rollouts 0/180 vs 18/180, one-sided Fisher p that the second is higher = {p:.2g})" in md
