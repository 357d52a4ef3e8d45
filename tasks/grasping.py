"""Prefect tasks of the grasp stage: one optimise-and-lift trial per (object, method), then the
paper's Table 1. Trials of different objects are independent tasks; the work is the library's
(``bigrasp.grasp.dataset_trial``, ``bigrasp.reporting.grasp_tables``)."""
from __future__ import annotations

import contextvars
import logging
import threading
from collections import Counter
from pathlib import Path

from prefect import get_run_logger, task
from prefect.artifacts import create_table_artifact
from prefect.exceptions import MissingContextError

from bigrasp.grasp.dataset_trial import dataset_trial, trial_inputs
from bigrasp.grasp.outcome import trial_line
from bigrasp.grasp.study import study_config
from bigrasp.reporting.grasp_tables import write_grasp_tables
from bigrasp.worker_pool import spawn_pool

from .caching import artifact_task

GRASP = ("bigrasp.grasp", "bigrasp.hands", "bigrasp.sim")


@artifact_task("grasp-trial", *GRASP, unkeyed=("maps_dir",))
def grasp_trial_task(work: str, root: str, stamp: str, object_id: str, method: str, maps_dir: str,
                     grasp: dict) -> dict:
    """One trial, keyed on ``stamp`` (``trial_inputs``: the content of the object's record, mesh and
    predicted contacts) instead of the maps' folder, whose path changes with every evaluation."""
    return in_trial_process(dataset_trial, work, root, object_id, method, maps_dir, study_config(grasp))


# the worker processes of the running ``grasp_trials`` (None: a trial runs in the calling thread)
_TRIAL_POOL: contextvars.ContextVar = contextvars.ContextVar("bigrasp_grasp_trial_pool", default=None)


def in_trial_process(fn, *args):
    """``fn(*args)`` in one of the worker processes of the running ``grasp_trials``, or here when
    there is none; the caller's thread waits for the result (an exception comes back as raised)."""
    pool = _TRIAL_POOL.get()
    return fn(*args) if pool is None else pool.submit(fn, *args).result()


def grasp_trials(cache: str, trials: list[tuple[str, str]], *, root: str, maps_dir: str,
                 grasp: dict, workers: int = 1) -> list[dict]:
    """``grasp_trial_task`` for every (object, method), the rows in that order; with ``workers`` > 1
    that many run side by side, taken in ``spread_by_object``'s order, each trial's work in one of
    ``workers`` spawned processes, torch on one thread.

    Why processes: PyBullet holds Python's lock while it steps (two threads stepping two worlds take
    as long as one after the other), and the lift tests, the seating and the MuJoCo check are half
    of a trial's time; the optimiser's torch does release it. Measured on 2 cores, 8 trials (4 test
    objects, both methods): 103.8 s in two threads, 73.7 s in two processes (spawn and imports
    included, about 6 s), the same rows. The Prefect task calls and the progress lines stay in this
    process, one thread per worker (``in_trial_process`` hands each trial's library call to the
    pool); the hand URDFs are written before the workers start, the VHACD cache is under a file
    lock. torch here is put on one thread too (restored after), so the trials' cache keys
    (``numeric_env``) name the thread count their work ran with."""
    progress = _trial_progress(len(trials))

    def one(oid: str, method: str) -> dict:
        row = grasp_trial_task(cache, root=root, stamp=trial_inputs(root, oid, method, maps_dir),
                               object_id=oid, method=method, maps_dir=maps_dir, grasp=grasp)
        progress(row)
        return row

    if workers <= 1 or len(trials) <= 1:
        return [one(oid, m) for oid, m in trials]
    from concurrent.futures import ThreadPoolExecutor

    import torch

    from bigrasp.grasp.study import hand_urdfs

    study = study_config(grasp)
    hand_urdfs(study.hand_cache_dir or Path(cache) / "grasp-trial" / "_hands")
    before = torch.get_num_threads()
    torch.set_num_threads(1)
    procs = spawn_pool(workers)        # spawned, not forked: torch's and Prefect's threads run here
    pool = ThreadPoolExecutor(max_workers=workers)
    token = _TRIAL_POOL.set(procs)
    try:                               # each call in a copy of the flow's context (the pool with it)
        futures = {i: pool.submit(contextvars.copy_context().run, one, *trials[i]) for i in spread_by_object(trials)}
        return [futures[i].result() for i in range(len(trials))]
    finally:
        # stopped (SIGTERM, Ctrl-C) or failed: the queued trials are dropped, not run to the end
        # (a pool's exit would wait for all of them); the running ones finish, each in its cache.
        # After a normal end nothing is queued and this only joins the threads and the workers.
        _TRIAL_POOL.reset(token)
        pool.shutdown(wait=True, cancel_futures=True)
        procs.shutdown(wait=True, cancel_futures=True)
        torch.set_num_threads(before)


def spread_by_object(trials: list[tuple[str, str]]) -> list[int]:
    """The order in which side-by-side workers take ``trials`` ((object, method) pairs, indices
    into it): each object's first trial, objects in order, then each object's second, and so on
    (for every object with the same methods: all of one method's trials, then the next method's).

    An object's first trial builds its collision shape (``sim.object_body.prepare_object``: a
    convex decomposition, seconds to a minute for a CAD part) under a file lock. Taken in the
    given order, an object's two methods usually run side by side: one worker decomposes, the
    other waits on the lock with its core idle (a quick run's cad_006: 87 s and 90 s of synthesis
    for both, the decomposition most of it). Spread, the trials running together are different
    objects' and the second method finds every shape cached. Each trial's work and result are
    the same in any order; ``grasp_trials`` returns the rows in the given order."""
    seen: Counter = Counter()
    rank = []
    for oid, _ in trials:
        rank.append(seen[oid])
        seen[oid] += 1
    return sorted(range(len(trials)), key=lambda i: (rank[i], i))


def _trial_progress(total: int):
    """A callback logging ``trial_line`` for each finished trial (thread-safe: trials may run side by side)."""
    try:
        logger = get_run_logger()
    except MissingContextError:   # outside a flow run (a plain call): the module's logger
        logger = logging.getLogger(__name__)
    lock, done, lifted = threading.Lock(), Counter(), Counter()     # per method

    def report(row: dict) -> None:
        method = row.get("method", "?")
        with lock:
            done[method] += 1
            lifted[method] += bool(row.get("success"))
            logger.info("%s", trial_line(row, done.total(), total, lifted[method], done[method]))

    return report


@task(name="grasp-table")
def grasp_table_task(rows: list[dict], out_dir: str) -> dict:
    result, t1 = write_grasp_tables(rows, out_dir)
    if t1 is not None:
        create_table_artifact(key="bigrasp-table1", table=t1.reset_index().round(3).to_dict("records"),
                              description="grasp success rate per category (paper Table 1)")
    return result
