"""Which CPU kernels torch runs: ``kernels=native`` (default) or ``kernels=portable``.

``native``: the fastest kernels this CPU has (AVX2, AVX-512 ...). They round differently on
another CPU model, so a run reruns byte-identically on the same CPU type only (a kept 3x3 NN log
parted after about 3,000 iterations on another model). ``portable``: MKL's conditional numerical
reproducibility mode (``MKL_CBWR=COMPATIBLE``) and ATen's plain kernels
(``ATEN_CPU_CAPABILITY=default``), which give the same digits on any x86-64 CPU. Each of the two
variables alone is not enough, and both are read once, when torch loads: the entry point sets
them and restarts itself (:func:`ensure`) before torch is imported by the run. Its cost per
architecture and world: docs/BENCHMARKS.md ("Portable kernels"). This module imports no torch.
"""

from __future__ import annotations

import os
import sys

KERNELS = ("native", "portable")
PORTABLE_ENV = {"MKL_CBWR": "COMPATIBLE", "ATEN_CPU_CAPABILITY": "default"}
#: The CPU flags that decide which kernels ``native`` runs.
KERNEL_FLAGS = ("sse4_2", "avx", "avx2", "fma", "f16c", "avx512f", "avx512bw", "avx512vl", "avx512_vnni",
                "avx512_bf16", "amx_tile")


def check_kernels(kernels) -> str:
    if kernels not in KERNELS:
        raise ValueError(f"kernels: expected one of {', '.join(KERNELS)}; got {kernels!r}")
    return kernels


def current() -> str:
    """The kernels this process runs: ``portable`` when both variables are set, else ``native``."""
    return "portable" if all(os.environ.get(k) == v for k, v in PORTABLE_ENV.items()) else "native"


def ensure(kernels: str, argv: list[str], module: str = "qdrl_torchrl.train") -> None:
    """For ``kernels=portable`` in a process without the variables: restart ``python -m module
    argv`` with them set (the same pid, exec), since torch reads them once, when it loads."""
    if kernels == "portable" and current() != "portable":
        sys.stdout.flush()
        sys.stderr.flush()
        os.execve(sys.executable, [sys.executable, "-m", module, *argv], {**os.environ, **PORTABLE_ENV})


def cpu() -> dict:
    """What meta.json records of the CPU: its model, the flags of :data:`KERNEL_FLAGS` it has, the
    kernels this process runs and (torch loaded) the capability ATen dispatches to."""
    model, flags = None, set()
    try:
        with open("/proc/cpuinfo") as fh:
            for line in fh:
                key, _, value = line.partition(":")
                if key.strip() == "model name" and model is None:
                    model = value.strip()
                elif key.strip() == "flags" and not flags:
                    flags = set(value.split())
    except OSError:
        pass
    if model is None:
        import platform

        model = platform.processor() or platform.machine()
    out = {"model": model, "flags": [f for f in KERNEL_FLAGS if f in flags], "kernels": current()}
    torch = sys.modules.get("torch")
    if torch is not None:
        out["capability"] = torch.backends.cpu.get_cpu_capability()
    return out


def other_cpu_warning(meta: dict) -> str | None:
    """One line when a run made with native kernels on another CPU model is rerun or resumed
    here (its CSVs may part from the original's); None otherwise."""
    made = meta.get("cpu") if isinstance(meta, dict) else None
    if not isinstance(made, dict) or made.get("kernels") == "portable":
        return None
    here = cpu()["model"]
    if made.get("model") in (None, here):
        return None
    return (f"warning: this run was made with native kernels on {made.get('model')}, and this is {here}: its "
            "CSVs may part from the original's after some thousand iterations; runs made with kernels=portable "
            "rerun the same on any x86-64 CPU")
