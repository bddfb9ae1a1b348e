"""The local runner's worker processes: the flow's tasks run in threads and hand their one
library call to these. No Prefect here: the pool is plain `concurrent.futures`, started
by the command line (`start_forkserver`) and by the flows (`worker_processes`).

Prefect's own process pool starts every worker as a fresh interpreter that imports Prefect
and the whole flow, then runs Prefect's task engine there for each task: on two cores,
5.1 s before the first result and 57 ms a task (`bench_pipeline`), more than the work of a
small shard, so two workers ran slower than one. Here Prefect runs the tasks in threads
(4 ms a task) and each task's work goes to a process pool made for the run. Its workers
fork from a forkserver that imports the library stages once, never Prefect. The command
starts that forkserver (`start_forkserver`) while it waits for Prefect's server to boot, so
its imports cost the run no time and the workers are ready by the time the first shard is.

The forkserver, not fork: the flow's process holds Prefect's threads, which a forked child
must not inherit. Workers only ever call library functions (importable by name), so a
worker's result is exactly what the call would return in the flow's process.

A killed run must leave no worker behind to write into the warehouse after it. Python's
pool workers do not notice their parent's death (each holds both ends of its own job
pipe, and the forkserver waits for them), so every worker watches the run's process and
exits the moment it is gone; the forkserver then exits too.
"""

from __future__ import annotations

import multiprocessing
import multiprocessing.forkserver
import os
import select
import signal
import threading
import time
from collections.abc import Callable, Iterator
from concurrent.futures import ProcessPoolExecutor
from contextlib import contextmanager
from multiprocessing import resource_tracker
from typing import TypeVar

from llara_data.processes import is_running

T = TypeVar("T")

PRELOAD = [
    "llara_data.stages.collect",
    "llara_data.stages.imports",
    "llara_data.stages.annotate",
    "llara_data.stages.generate",
    "llara_data.stages.audit",
    "llara_data.policy.evaluation",
    "pyarrow.dataset",  # a worker's first Parquet read imports it, and pandas with it (about 0.3 s)
]

_pool: ProcessPoolExecutor | None = None
_apart: set[ProcessPoolExecutor] = set()  # the pools of `call_apart` calls under way


def _ready() -> None:
    """A first job for each worker: starting them all now, not when work arrives."""


def _exit_with(run: int) -> None:
    """Worker initializer: end this worker as soon as the run's process `run` ends. Ctrl-C
    reaches every process of the terminal's group; the run's process handles it for all (it
    stops the workers), so a worker ignores it rather than print its own traceback."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    threading.Thread(target=_wait_then_exit, args=(run,), name="exit-with-run", daemon=True).start()


def _wait_then_exit(run: int) -> None:
    try:
        handle = os.pidfd_open(run)  # readable once the process has ended (Linux)
    except (AttributeError, OSError):
        while is_running(run):
            time.sleep(0.5)
    else:
        select.select([handle], [], [])
    os._exit(1)


def _context() -> multiprocessing.context.ForkServerContext:
    context = multiprocessing.get_context("forkserver")
    context.set_forkserver_preload(PRELOAD)  # read only when the forkserver starts
    return context


def start_forkserver(workers: int) -> None:
    """Start the forkserver (importing PRELOAD) now, if a run of `workers` will use it: the
    command calls this while it waits for Prefect's server, the one time it has a core idle."""
    if workers > 1:
        _context()
        multiprocessing.forkserver.ensure_running()


@contextmanager
def worker_processes(workers: int) -> Iterator[None]:
    """While the stages that use them run: `workers` processes that `call` sends work to
    (none for one worker: work then runs in the task's own thread)."""
    global _pool
    if workers <= 1 or _pool is not None:
        yield
        return
    with ProcessPoolExecutor(max_workers=workers, mp_context=_context(), initializer=_exit_with, initargs=(os.getpid(),)) as pool:
        for _ in range(workers):
            pool.submit(_ready)
        _pool = pool
        try:
            yield
        finally:
            _pool = None


def stop_now() -> None:
    """Kill the run's worker processes at once (a hard stop: Ctrl-C)."""
    pools = [p for p in (_pool, *_apart) if p is not None]
    if not pools:
        return
    for pool in pools:
        for process in list(getattr(pool, "_processes", {}).values()):
            if process.is_alive():
                process.kill()
    tracker = getattr(resource_tracker, "_resource_tracker", None)  # would warn of the pool's semaphores
    if getattr(tracker, "_pid", None):
        os.kill(tracker._pid, signal.SIGKILL)


def call(function: Callable[..., T], *args: object, **kwargs: object) -> T:
    """`function(*args, **kwargs)` in one of the run's worker processes, or here when it has
    none (one worker, or a task running on a Dask worker)."""
    return function(*args, **kwargs) if _pool is None else _pool.submit(function, *args, **kwargs).result()


def call_apart(workers: int, function: Callable[..., T], *args: object, **kwargs: object) -> T:
    """`function(*args, **kwargs)` in a process of its own, forked for this call, when the run
    has `workers` > 1; here otherwise. For work the flow does beside its own (the audit,
    while the mix runs in the flow's process) once the worker processes, and the memory
    they hold, are gone."""
    if workers <= 1:
        return function(*args, **kwargs)
    with ProcessPoolExecutor(max_workers=1, mp_context=_context(), initializer=_exit_with, initargs=(os.getpid(),)) as pool:
        _apart.add(pool)
        try:
            return pool.submit(function, *args, **kwargs).result()
        finally:
            _apart.discard(pool)
