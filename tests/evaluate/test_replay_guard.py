"""Regression guard of replay (issue 25): the embedded default's first human take of each task,
made by synth at small frames (the motions do not depend on the frame size) and run through the
data half with the repository's params, replayed on the simulated robot; each task's exact outcome
is asserted, success or the stage it fails at, so any change to the data half or the executor shows.
The replay report's re-run must give the same outcome."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from motiontrans.config import load_params
from motiontrans.evaluate.replay_report import replay_report
from motiontrans.evaluate.run import EvaluateConfig, ReplayInputs, evaluate
from motiontrans.testing.replay import DataHalf, HumanCampaign, human_replay_inputs

ROOT = Path(__file__).resolve().parents[2]
# task -> (session, success, score, first missed stage, prepared frames cut at the start), measured
# at the commit that added this test (per task the counts docs/evaluation.md gives for the embedded
# default: banana_plate 2/2, close_laptop 1/2, press_stapler 0/2, toy_bear_box 0/2, bread_bucket 0/1).
EXPECTED = {
    "banana_plate": ("banana_plate-h0000", True, 1.0, "", 13),
    "close_laptop": ("close_laptop-h0000", False, 0.25, "lt30", 14),
    "press_stapler": ("press_stapler-h0000", False, 0.75, "press_down", 11),
    "toy_bear_box": ("toy_bear_box-h0000", False, 0.25, "grasp", 14),
}
# bread_bucket's first take has no replay: ingest rejects it for a hand-tracking gap.
REJECTED = {"bread_bucket-h0000": "tracking_lost"}
TASKS = ("banana_plate", "bread_bucket", "close_laptop", "press_stapler", "toy_bear_box")


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> ReplayInputs:
    campaign = HumanCampaign(TASKS, episodes=1, seed=0)
    return human_replay_inputs(
        campaign, tmp_path_factory.mktemp("replay-guard"), DataHalf.from_params(ROOT / "params.yaml")
    )


def _config() -> EvaluateConfig:
    config = load_params(ROOT / "params.yaml", "evaluate", EvaluateConfig)
    return dataclasses.replace(
        config, policy="replay", tasks=TASKS, record=False, workers=1, width=32, height=18
    )


@pytest.mark.slow
def test_each_human_task_replays_as_measured(inputs: ReplayInputs, tmp_path: Path) -> None:
    result = evaluate(_config(), tmp_path / "replay", replay=inputs)
    got = {}
    for r in result.results:
        o = r.result.outcome
        missed = next((s.name for s in o.report.stages if not s.achieved), "")
        label = str(o.extra.get("label", ""))
        dropped = int(label.split("from frame ")[1].rstrip(")")) if "from frame" in label else 0
        got[o.task] = (r.job.session_id, o.success, round(o.score, 3), missed, dropped)
    assert got == EXPECTED
    for session, reason in REJECTED.items():
        facts = json.loads((inputs.prepared / session / "episode.json").read_text())
        assert (facts["status"], reason in facts["reason"]) == ("ingest: rejected", True), facts


@pytest.mark.slow
def test_the_report_reruns_the_replays(inputs: ReplayInputs, tmp_path: Path) -> None:
    facts = replay_report(_config(), inputs, tmp_path / "report")
    assert [(f["session"], f["success"], f["score"], f["first_missed"]) for f in facts] == [
        (session, ok, score, missed) for session, ok, score, missed, _ in EXPECTED.values()
    ]
    bp = facts[0]
    assert (bp["held"], bp["prepared_closure_end"], bp["human_release_in_episode"]) == ("banana", 0.0, True)
    figures = [f"{task}-{session}.png" for task, (session, *_) in EXPECTED.items()]
    assert sorted(p.name for p in (tmp_path / "report").iterdir()) == sorted(
        [*figures, "report.md", "summary.json"]
    )
