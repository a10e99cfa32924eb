"""``motiontrans evaluate`` with the DDIM start noise fixed per rollout: every plan of a rollout
starts from the same x_T (drawn once from the rollout's policy seed), instead of a fresh draw per
plan. DDIM with eta 0 is deterministic given x_T, so the policy then picks the same mode plan after
plan. An experiment, not an option of the project: measured on the learn preset's run B at step
6,500 (docs/findings/learn.md, "The closed loop"), it was within the evaluation's noise.

    .venv/bin/python bench/fixed_noise_eval.py evaluate --model MODEL --out OUT --params params.yaml

Works with ``evaluate.workers: 1`` (in process) and with spawned workers (they import this file as
their main module, so the patch applies there too).
"""

from __future__ import annotations

import sys
import weakref
from pathlib import Path
from typing import Any

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from motiontrans.policy.kernels import pin_cpu_kernels

pin_cpu_kernels()  # before torch loads, as the evaluate stage does

import torch  # noqa: E402

from motiontrans.policy import policy as _policy  # noqa: E402

_act = _policy.Policy.act
_start_seeds: weakref.WeakKeyDictionary[_policy.Policy, int] = weakref.WeakKeyDictionary()  # per rollout


def _act_with_fixed_start_noise(self: _policy.Policy, obs: Any) -> Any:
    seed = _start_seeds.get(self)
    if seed is None:  # one Policy per rollout (the session's reset)
        seed = _start_seeds[self] = int(torch.randint(0, 2**31 - 1, (1,), generator=self.generator))
    self.generator = torch.Generator().manual_seed(seed)
    return _act(self, obs)


_policy.Policy.act = _act_with_fixed_start_noise  # type: ignore[method-assign]

if __name__ == "__main__":
    from commands.cli import main

    main()
