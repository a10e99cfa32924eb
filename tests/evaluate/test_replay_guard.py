"""Regression guard of replay (issue 25): the embedded default's first human take of each task,
made by synth at small frames (the motions do not depend on the frame size) and run through the
data half with the repository's params, replayed on the simulated robot; each task's exact outcome
is asserted, success or the stage it fails at, so any change to the data half or the executor shows.
The replay report's re-run must give the same outcome."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pytest

from motiontrans.config import load_params
from motiontrans.evaluate.replay_report import replay_report
from motiontrans.evaluate.run import EvaluateConfig, ReplayInputs, evaluate
from motiontrans.testing.replay import DataHalf, HumanCampaign, human_replay_inputs

ROOT = Path(__file__).resolve().parents[2]
# task -> (session, success, score, first missed stage, prepared frames cut at the start), measured
# at the commit that added this test. Only banana_plate is measured so far (the other human tasks
# of the embedded default take minutes each on the shared cores; bench/replay_sr.py --seeds 1).
EXPECTED = {
    "banana_plate": ("banana_plate-h0000", True, 1.0, "", 13),
}


@pytest.fixture(scope="module")
def inputs(tmp_path_factory: pytest.TempPathFactory) -> ReplayInputs:
    campaign = HumanCampaign(tuple(EXPECTED), episodes=1, seed=0)
    return human_replay_inputs(
        campaign, tmp_path_factory.mktemp("replay-guard"), DataHalf.from_params(ROOT / "params.yaml")
    )


def _config() -> EvaluateConfig:
    config = load_params(ROOT / "params.yaml", "evaluate", EvaluateConfig)
    return dataclasses.replace(
        config, policy="replay", tasks=tuple(EXPECTED), record=False, workers=1, width=32, height=18
    )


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


def test_the_report_reruns_the_replays(inputs: ReplayInputs, tmp_path: Path) -> None:
    facts = replay_report(_config(), inputs, tmp_path / "report")
    assert [(f["session"], f["success"], f["score"], f["first_missed"]) for f in facts] == [
        (session, ok, score, missed) for session, ok, score, missed, _ in EXPECTED.values()
    ]
    bp = facts[0]
    assert (bp["held"], bp["prepared_closure_end"], bp["human_release_in_episode"]) == ("banana", 0.0, True)
    assert sorted(p.name for p in (tmp_path / "report").iterdir()) == [
        "banana_plate-banana_plate-h0000.png",
        "report.md",
        "summary.json",
    ]
