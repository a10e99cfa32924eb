"""Issue 14's "done when": a sim evaluation whose model is served by ``motiontrans serve-policy``
(a child process on an OS-chosen loopback port) gives the rollouts of the in-process path for the
same seeds: the same SR and Score, the same commands and recordings, bit for bit."""

from __future__ import annotations

import json
from collections.abc import Callable
from pathlib import Path

import numpy as np
import polars as pl
import pytest

from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.errors import ConfigError
from motiontrans.evaluate.run import EvaluateConfig, EvaluationResult, evaluate
from tests.dataset.conftest import SMALL
from tests.policy.conftest import TINY
from tests.policy.helpers import write_random_checkpoint

TASK = "press_mouse"


def _commands(result: EvaluationResult) -> list[np.ndarray]:
    out = []
    for r in result.results:
        assert r.result.log is not None
        out.extend(np.concatenate([c.wrist_pose.ravel(), c.hand_joints]) for c in r.result.log.commands)
    return out


def test_served_and_in_process_rollouts_are_equal(tmp_path: Path, make_shards: Callable[..., Path]) -> None:
    shards = make_shards(sessions=(("h-a", "human", TASK, 20), ("r-a", "robot", TASK, 20)))
    model = write_random_checkpoint(ShardDataset(shards, LoaderConfig()), TINY, tmp_path / "model", SMALL)
    base = EvaluateConfig(
        tasks=(TASK,), arrangements=1, workers=1, width=48, height=27, time_limit_s=1.0, policy_seed=3
    )
    local = evaluate(base, tmp_path / "local", checkpoint=model)
    served = evaluate(
        EvaluateConfig(**{**base.__dict__, "transport": "server"}), tmp_path / "served", checkpoint=model
    )
    assert json.loads((tmp_path / "served" / "metrics.json").read_text())["tasks"][TASK]["rollouts"] == 1
    for name in ("metrics.json", "table.md", "rollouts.parquet"):  # no measured time in the outputs
        assert (tmp_path / "local" / name).read_bytes() == (tmp_path / "served" / name).read_bytes(), name
    a = pl.read_parquet(tmp_path / "local" / "rollouts.parquet")
    assert a["plans"][0] >= 1
    ca, cb = _commands(local), _commands(served)
    assert len(ca) == len(cb) == a["steps"][0]
    assert all(np.array_equal(x, y) for x, y in zip(ca, cb, strict=True))
    (ra,), (rb,) = ((tmp_path / d / "rollouts").glob("*.mcap") for d in ("local", "served"))
    assert ra.read_bytes() == rb.read_bytes()


def test_an_unknown_transport_is_a_config_error() -> None:
    with pytest.raises(ConfigError, match="unknown transport 'carrier-pigeon'"):
        EvaluateConfig(transport="carrier-pigeon")
