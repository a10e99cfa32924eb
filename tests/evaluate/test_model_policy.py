"""The ``model`` policy: a checkpoint drives the simulated robot through the same path."""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path

from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.evaluate.policies import PolicySpec, make_policy
from motiontrans.evaluate.rollout import run_rollout
from motiontrans.evaluate.run import EvaluateConfig
from motiontrans.sim.env import FAILURE_TIMEOUT, FAILURE_UNREACHABLE, MotionTransEnv
from tests.dataset.conftest import SMALL
from tests.policy.conftest import TINY
from tests.policy.helpers import write_random_checkpoint

TASK = "press_mouse"


def test_a_checkpoint_rolls_out_reproducibly(tmp_path: Path, make_shards: Callable[..., Path]) -> None:
    shards = make_shards(sessions=(("h-a", "human", TASK, 20), ("r-a", "robot", TASK, 20)))
    model_dir = write_random_checkpoint(ShardDataset(shards, LoaderConfig()), TINY, tmp_path / "model", SMALL)
    policy = make_policy(PolicySpec("model", checkpoint=model_dir))
    assert (policy.action_horizon, policy.image_history) == (16, 1)
    env = MotionTransEnv(TASK, width=48, height=27)
    try:
        runs = [
            run_rollout(env, policy, EvaluateConfig().loop(), 0, policy_seed=7, options={"max_steps": 20})
            for _ in range(2)
        ]
    finally:
        env.close()
    a, b = (r.outcome for r in runs)
    assert a.failure in (FAILURE_TIMEOUT, FAILURE_UNREACHABLE) and a.report == b.report
    assert runs[0].steps == runs[1].steps and runs[0].plans >= 1
