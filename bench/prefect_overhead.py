"""No-op Prefect tasks, for `bench_pipeline`'s figures of what Prefect itself costs per task.

A module of its own: process-pool workers import the module of the tasks they run, and the
benchmark's main module must stay free of Prefect so that the pipeline's worker processes,
which import it, start as they would under the console script.
"""

from __future__ import annotations

import time

from prefect import flow, task
from prefect.cache_policies import NO_CACHE
from prefect.task_runners import ProcessPoolTaskRunner, TaskRunner, ThreadPoolTaskRunner


@task(cache_policy=NO_CACHE)
def noop(i: int) -> int:
    return i


@flow
def noops(n: int) -> tuple[float, float]:
    """(seconds to the first task's result, seconds to the last)."""
    start = time.perf_counter()
    futures = [noop.submit(i) for i in range(n)]
    futures[0].result()
    first = time.perf_counter() - start
    for future in futures:
        future.result()
    return first, time.perf_counter() - start


def per_task(runner: TaskRunner, n: int) -> dict[str, float]:
    """Start-up (to the first result) and the cost of each further task, in one flow."""
    first, last = noops.with_options(task_runner=runner)(n)
    return {"first_result_s": round(first, 2), "ms_per_task": round(1000 * (last - first) / (n - 1), 1)}


def thread_overhead(n: int) -> dict[str, float]:
    per_task(ThreadPoolTaskRunner(max_workers=1), 5)  # warm up
    return per_task(ThreadPoolTaskRunner(max_workers=1), n)


def process_pool_overhead(n: int, workers: int) -> dict[str, float]:
    return per_task(ProcessPoolTaskRunner(max_workers=workers), n)
