"""Timing helpers for `bigrasp bench`: best-of-n wall time and peak memory of a call."""
from __future__ import annotations

import resource
import threading
import time
from collections.abc import Callable

import torch


def best_time(fn: Callable[[], object], repeats: int = 3, warmup: int = 1) -> float:
    for _ in range(warmup):
        fn()
    best = float("inf")
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def matmul_gflops(n: int = 2048, repeats: int = 5) -> float:
    """The machine's fp32 GEMM rate with torch's current threads (2·n³ FLOPs per product)."""
    a, b = torch.randn(n, n), torch.randn(n, n)
    t = best_time(lambda: a @ b, repeats=repeats, warmup=2)
    return 2.0 * n ** 3 / t / 1e9


def rss_mib() -> float:
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def peak_rss_during(fn: Callable[[], object], interval: float = 0.005) -> tuple[float, float, object]:
    """(peak RSS MiB while ``fn`` runs, wall seconds, result): sampled from a watcher thread, so it
    measures this call rather than the process's lifetime peak."""
    peak = [rss_mib()]
    done = threading.Event()

    def watch() -> None:
        while not done.is_set():
            peak[0] = max(peak[0], rss_mib())
            time.sleep(interval)

    w = threading.Thread(target=watch, daemon=True)
    w.start()
    t0 = time.perf_counter()
    try:
        result = fn()
    finally:
        done.set()
        w.join()
    return peak[0], time.perf_counter() - t0, result
