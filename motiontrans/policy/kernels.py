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
``import torch``. A variable already set is left alone (a deliberate override). Processes started
later (evaluation workers, a policy server) inherit them.

:func:`torch_runtime` is the one set-up every entry point calls first thing (the train, finetune and
evaluate stages, ``serve-policy``, the evaluation's worker processes, the benchmarks): the pin, then
the process's torch thread count where the entry point fixes one. :func:`torch_threads` sets the
count for a block and restores it.

A child process must run its parent's kernels, or a served policy would not give the in-process
chunks: a pinned parent's children inherit the pins; an unpinned parent (a test, a notebook) starts
its children with :data:`NATIVE_KERNELS_ENV` set (:func:`child_kernel_environment`), under which
the pin does nothing and torch picks its kernels from the CPU as the parent's did.
"""

from __future__ import annotations

import contextlib
import os
import platform
import sys
from collections.abc import Iterator, Mapping

# Variable -> value, as each library's documentation names them.
PINNED_KERNELS: Mapping[str, str] = {
    "ATEN_CPU_CAPABILITY": "avx2",
    "ONEDNN_MAX_CPU_ISA": "AVX2",
    "MKL_CBWR": "COMPATIBLE",
}
_X86_64 = frozenset({"x86_64", "amd64"})
# Set (to "1") in the environment: leave torch's kernel choice to the CPU, no pin (a deliberate
# override, as a pin variable already set is).
NATIVE_KERNELS_ENV = "MOTIONTRANS_NATIVE_KERNELS"


def pin_cpu_kernels() -> bool:
    """Pin torch's CPU kernel paths (see the module docstring) in this process and its children.

    Does nothing, and returns False, when torch is already imported (the libraries may have read
    their settings, and a half-pinned process would disagree with its own children), off x86-64
    (the variables name x86 instruction sets) or under :data:`NATIVE_KERNELS_ENV`. Returns True
    when the pin is in place."""
    if "torch" in sys.modules or platform.machine().lower() not in _X86_64:
        return False
    if os.environ.get(NATIVE_KERNELS_ENV) == "1":
        return False
    for name, value in PINNED_KERNELS.items():
        os.environ.setdefault(name, value)
    return True


def kernels_pinned() -> bool:
    """Whether this process runs with the pinned kernel paths (its environment holds each pin, as
    set by :func:`pin_cpu_kernels` here or by the parent process)."""
    return all(os.environ.get(name) == value for name, value in PINNED_KERNELS.items())


def child_kernel_environment() -> dict[str, str]:
    """What a child process's environment needs (beyond this one's) to run this process's kernels:
    nothing when this process is pinned (the child inherits the pins), else the native override."""
    return {} if kernels_pinned() else {NATIVE_KERNELS_ENV: "1"}


def torch_runtime(threads: int | None = None) -> bool:
    """An entry point's torch set-up, before anything imports torch: pin the CPU kernels, then, when
    ``threads`` is given, fix torch's intra-op thread count for the process (a parallel reduction's
    rounding depends on how many threads split it: one thread is what training, evaluation and a
    served policy agree on). Returns whether the pinned kernels are in force (False off x86-64, or
    when torch was imported unpinned first)."""
    if threads is not None and threads < 1:
        raise ValueError(f"torch threads must be at least 1, got {threads}")
    pinned = pin_cpu_kernels() or kernels_pinned()
    if threads is not None:
        import torch

        torch.set_num_threads(threads)
    return pinned


@contextlib.contextmanager
def torch_threads(threads: int) -> Iterator[None]:
    """Run the block with ``threads`` torch intra-op threads (0: as they are), then restore them."""
    if threads < 0:
        raise ValueError(f"torch threads must be >= 0, got {threads}")
    import torch

    previous = torch.get_num_threads()
    if threads:
        torch.set_num_threads(threads)
    try:
        yield
    finally:
        torch.set_num_threads(previous)
