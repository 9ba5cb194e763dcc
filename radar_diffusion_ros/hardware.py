"""What this computer's CPU is and can do, for benchmark headers and precision/provider choices.

Read from ``/proc/cpuinfo`` (Linux), so the runtime needs neither torch nor OpenVINO to answer.
Benchmarks print :func:`describe_cpu` because their numbers depend on it: native bf16 (AVX512-BF16
or AMX) is what makes bf16 training and OpenVINO bf16 inference fast; without it torch emulates
bf16 (much slower than fp32) and OpenVINO runs a bf16 hint in fp32.
"""

from __future__ import annotations

import functools
import os
import platform

NATIVE_BF16_FLAGS = ("avx512_bf16", "amx_bf16")


@functools.lru_cache(maxsize=1)
def _cpuinfo() -> dict[str, str]:
    """The first processor's ``key: value`` lines of /proc/cpuinfo (empty where there is none)."""
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as handle:
            text = handle.read()
    except OSError:
        return {}
    info: dict[str, str] = {}
    for line in text.split("\n\n", 1)[0].splitlines():
        key, sep, value = line.partition(":")
        if sep:
            info[key.strip()] = value.strip()
    return info


def cpu_model() -> str:
    return _cpuinfo().get("model name") or platform.processor() or platform.machine() or "unknown CPU"


def cpu_flags() -> frozenset[str]:
    return frozenset(_cpuinfo().get("flags", "").split())


def cpu_has_native_bf16() -> bool:
    """AVX512-BF16 or AMX-BF16: bf16 arithmetic in hardware."""
    return any(flag in cpu_flags() for flag in NATIVE_BF16_FLAGS)


def describe_cpu() -> str:
    """e.g. ``AMD EPYC, 2 CPUs, AVX2, no native bf16`` or ``Intel(R) Xeon(R) ..., 2 CPUs, AVX-512, AMX``."""
    flags = cpu_flags()
    vector = "AVX-512" if "avx512f" in flags else "AVX2" if "avx2" in flags else platform.machine()
    bf16 = "AMX" if "amx_bf16" in flags else "AVX512-BF16" if "avx512_bf16" in flags else "no native bf16"
    return f"{cpu_model()}, {os.cpu_count()} CPUs, {vector}, {bf16}"


BLAS_THREAD_VARIABLES = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")


def limit_blas_threads(threads: int = 1) -> str | None:
    """Cap numpy/scipy's BLAS thread pools at ``threads`` unless the user set a ``*_NUM_THREADS``; a warning or None.

    After each call OpenBLAS's idle workers spin for about 2^28 cycles (~0.1 s): the RAH's small
    matrix products left one core busy-waiting through the onnxruntime inference that follows, on a
    2-core computer the core its second thread needs. Needs threadpoolctl (requirements.txt); without
    it the pools stay as they are and the returned line says so.
    """
    if any(os.environ.get(name) for name in BLAS_THREAD_VARIABLES):
        return None
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return (
            "BLAS threads not limited (pip install threadpoolctl, or set OPENBLAS_NUM_THREADS=1): "
            "idle OpenBLAS workers spin on the cores the inference needs"
        )
    threadpool_limits(limits=threads, user_api="blas")
    return None
