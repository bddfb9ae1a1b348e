"""Issue 10 benchmark: end-to-end episodes per second with 1 and 2 workers, the scaling
efficiency, and Prefect's own cost per task.

    python -m bench.bench_pipeline [--sizes 32,128] [--out FILE]

Each size (episodes per task, over four tasks) runs the real flow in a fresh warehouse
with 1 and then 2 workers, on one Prefect server started for the benchmark (so server
start-up is not counted), after a small warm-up run. Prefect's cost per task is measured
with flows of no-op tasks on the same server: on threads (what the pipeline's tasks run
on) and, for comparison, on Prefect's process pool, which the local runner no longer uses
(`llara_data.workers` says why).

Prefect and the flow are imported inside `main`: the pipeline's worker processes import
this module (as they import the console script's), and should not pay for them.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

from bench.common import write_result

TASKS = ("visual_manipulation", "rotate", "same_shape", "novel_noun")


def timed_run(episodes: int, workers: int) -> float:
    from llara_data.config import RunConfig
    from llara_data_flows.pipeline import run_pipeline

    with tempfile.TemporaryDirectory() as tmp:
        config = RunConfig(tasks=TASKS, episodes_per_task=episodes, workers=workers, audit_episodes=0, warehouse=tmp)
        start = time.perf_counter()
        run_pipeline(config)
        return time.perf_counter() - start


def scaling(episodes: int) -> dict[str, float]:
    one, two = timed_run(episodes, 1), timed_run(episodes, 2)
    total = episodes * len(TASKS)
    return {
        "episodes": total,
        "seconds_1_worker": round(one, 2),
        "seconds_2_workers": round(two, 2),
        "episodes_per_s_1_worker": round(total / one, 2),
        "episodes_per_s_2_workers": round(total / two, 2),
        "scaling_efficiency_2_workers": round(one / (2 * two), 3),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sizes", default="32,128", help="episodes per task, one measurement each")
    parser.add_argument("--noops", type=int, default=100, help="no-op tasks for the overhead figures")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    os.environ.setdefault("PREFECT_HOME", tempfile.mkdtemp(prefix="llara-bench-prefect-"))
    from llara_data_cli.common import PREFECT_DEFAULTS

    for key, value in PREFECT_DEFAULTS.items():
        os.environ.setdefault(key, value)
    from prefect.testing.utilities import prefect_test_harness

    from bench.prefect_overhead import process_pool_overhead, thread_overhead

    with prefect_test_harness(server_startup_timeout=120):
        threads = thread_overhead(args.noops)
        processes = process_pool_overhead(args.noops, 2)
        timed_run(2, 2)  # warm up: imports, texture cache, the server's first flow
        runs = {f"{n}_per_task": scaling(n) for n in map(int, args.sizes.split(","))}
    write_result(
        "pipeline",
        {
            "tasks": list(TASKS),
            "runs": runs,
            "prefect_ms_per_task": threads["ms_per_task"],
            "prefect_process_pool_2_workers": processes,
            "note": "the local runner: Prefect tasks on threads, their work in forkserver worker processes",
        },
        args.out,
    )


if __name__ == "__main__":
    main()
