"""Spawned worker processes for the grasp trials (``bigrasp run``'s grasp stage, ``bigrasp predict
--grasp``): PyBullet holds Python's lock while it steps, so trials in threads take turns; in
processes they run side by side. Spawned, not forked: the caller has torch's (and Prefect's)
threads running. Each worker runs torch on one thread, as the optimiser is fastest on small
tensors and the workers share the cores."""
from __future__ import annotations

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor


def one_thread_worker() -> None:
    """A worker's initialiser: the numeric libraries and torch on one thread."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = "1"
    import torch
    torch.set_num_threads(1)


def spawn_pool(workers: int) -> ProcessPoolExecutor:
    """``workers`` spawned processes, each initialised by ``one_thread_worker``."""
    return ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"), initializer=one_thread_worker)
