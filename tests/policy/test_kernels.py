"""The pinned CPU kernels: training steps and sampling give the same bits under an emulated AVX2
machine as on this one (motiontrans.policy.kernels)."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

from motiontrans.policy.kernels import PINNED_KERNELS, pin_cpu_kernels

ROOT = Path(__file__).resolve().parents[2]

# Two AdamW steps and one DDIM sample of the tiny policy, in a fresh process that starts the way
# the train stage does (importing stages.train pins the kernels before torch is imported).
# Prints the kernel path torch took and a digest of the weights and the sampled chunk.
_STEPS_AND_SAMPLE = """
import hashlib, json, sys
from pathlib import Path
import stages.train  # noqa: F401
import numpy as np
import torch
from motiontrans.dataset.loader import LoaderConfig, ShardDataset
from motiontrans.policy.policy import build_model
from tests.policy.conftest import TINY

torch.set_num_threads(1)
torch.use_deterministic_algorithms(True)
dataset = ShardDataset(Path(sys.argv[1]), LoaderConfig())
torch.manual_seed(0)
model = build_model(TINY, dataset.config, len(dataset.tasks["task_name"]))
optimizer = torch.optim.AdamW(model.parameters(), lr=1e-3)
for step in range(2):
    loss = model(dataset.get_batch(np.arange(4) + 4 * step), torch.Generator().manual_seed(step), 0.2)
    optimizer.zero_grad()
    loss.backward()
    optimizer.step()
digest = hashlib.sha256()
for tensor in model.state_dict().values():
    digest.update(tensor.numpy().tobytes())
model.eval()
chunk = model.sample(dataset.get_batch(np.arange(2)), torch.Generator().manual_seed(0))
digest.update(chunk.numpy().tobytes())
print(json.dumps({"capability": torch.backends.cpu.get_cpu_capability(), "digest": digest.hexdigest()}))
"""

# What an AVX2-only x86-64 machine looks like to each kernel family (MKL's own switch; oneDNN's
# and ATen's caps equal the pin, so those two families are held by construction).
AVX2_MACHINE = {
    "MKL_ENABLE_INSTRUCTIONS": "AVX2",
    "DNNL_MAX_CPU_ISA": "AVX2",
    "ATEN_CPU_CAPABILITY": "avx2",
}


def test_training_and_sampling_bits_do_not_depend_on_the_cpu(colour_shards: Path) -> None:
    base = {k: v for k, v in os.environ.items() if k not in PINNED_KERNELS and k not in AVX2_MACHINE}
    base["PYTHONPATH"] = str(ROOT)
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _STEPS_AND_SAMPLE, str(colour_shards)],
            cwd=ROOT,
            env=env,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for env in (base, {**base, **AVX2_MACHINE})
    ]
    results = []
    for proc in procs:
        out, err = proc.communicate(timeout=120)
        assert proc.returncode == 0, err[-2000:]
        results.append(json.loads(out.strip().splitlines()[-1]))
    native, avx2 = results
    assert native["capability"] == avx2["capability"] == "AVX2"
    assert native["digest"] == avx2["digest"]


def test_no_pin_once_torch_is_imported() -> None:
    """A process whose torch may have read its settings is left as it is (its children too)."""
    import torch  # noqa: F401

    before = dict(os.environ)
    assert pin_cpu_kernels() is False
    assert dict(os.environ) == before
