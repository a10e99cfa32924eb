"""The same float bits on every x86-64 machine with AVX2: torch's CPU kernels pinned to one code path.

torch picks its CPU kernels by what the processor offers, and the paths round differently: on an
AVX-512 machine the policy trained 8 steps has other weights than under an emulated AVX2 machine,
through each of its three kernel families (measured with ``ATEN_CPU_CAPABILITY``,
``ONEDNN_MAX_CPU_ISA`` and ``MKL_ENABLE_INSTRUCTIONS`` one at a time). So ``dvc.lock`` from one
machine did not reproduce on another. :func:`pin_cpu_kernels` fixes each family's path:

- ``ATEN_CPU_CAPABILITY=avx2``: ATen's own vectorised kernels (element-wise ops, reductions,
  norms, the random draws), compiled once per ISA and free of run-time tuning;
- ``ONEDNN_MAX_CPU_ISA=AVX2``: the oneDNN (MKL-DNN) convolutions, JIT-compiled for at most AVX2;
- ``MKL_CBWR=COMPATIBLE``: MKL's GEMM in its conditional-numerical-reproducibility mode. MKL's
  documentation promises the same results with a fixed thread count on every processor for the
  ``COMPATIBLE`` branch only; the ``AVX2`` branch holds for Intel processors only (others fall
  back to ``AUTO``). The cost is small here: the matrices are tiny.

The minimum ISA is AVX2 with FMA (x86-64-v3: Intel Haswell, AMD Excavator / Zen and later): on an
older processor ATen falls back to its ``default`` kernels and the bits differ. The thread count is
fixed by the callers (one torch thread in deterministic training and in evaluation), which MKL's
reproducibility also requires. Cost on the project machine: training about 1.1x slower.

The libraries read these variables when they initialise, so the pin must come before the first
``import torch``; stage entry points call it first thing. A variable already set is left alone (a
deliberate override). Processes started later (evaluation workers, a policy server) inherit them.
"""

from __future__ import annotations

import os
import platform
import sys
from collections.abc import Mapping

# Variable -> value, as each library's documentation names them.
PINNED_KERNELS: Mapping[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_CBWR": "COMPATIBLE",
}
_X86_64 = frozenset({"x86_64", "amd64"})


def pin_cpu_kernels() -> bool:
    """Pin torch's CPU kernel paths (see the module docstring) in this process and its children.

    Does nothing, and returns False, when torch is already imported (the libraries may have read
    their settings, and a half-pinned process would disagree with its own children) or off x86-64
    (the variables name x86 instruction sets). Returns True when the pin is in place."""
    if "torch" in sys.modules or platform.machine().lower() not in _X86_64:
        return False
    for name, value in PINNED_KERNELS.items():
        os.environ.setdefault(name, value)
    return True
