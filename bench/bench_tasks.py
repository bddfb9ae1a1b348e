"""Issue 4 benchmark: for every registered task and each partition it exists in, how often
its oracle solves an episode, how often the same oracle solves it when each action goes
through LLaRA text first, and how many episodes a second a task simulates.

    python -m bench.bench_tasks [--seeds 50] [--tasks a,b] [--out FILE]

Oracle runs are `simulate_episode` itself (what the collect stage stores, prompt images
and both views after every step included), so its time gives episodes per second.
Through-text runs replay the rollout's loop on a bare world, executing
`policy.through_text(action)` instead of the oracle's action: what a text policy that
writes the oracle's answer would achieve. Targets: oracle at least 95 %, text at least 90 %.
"""

from __future__ import annotations

import argparse
import time
from collections.abc import Callable
from pathlib import Path

from bench.common import write_result
from llara_data.policy.text_action import solved_through_text
from llara_data.tasks import TASKS
from llara_data.tasks.episode_loop import simulate_episode

ORACLE_TARGET = 95.0
TEXT_TARGET = 90.0


def solved(run: Callable[[], bool], seed: int, errors: dict[str, str]) -> bool:
    """Whether a run succeeded; a run that raises counts as failed, its error kept by seed
    (a task still being written must not stop the benchmark of the others)."""
    try:
        return run()
    except Exception as error:  # noqa: BLE001 - reported in the result, not hidden
        errors[str(seed)] = f"{type(error).__name__}: {error}"
        return False


def measure_task(task: str, seeds: int) -> dict:
    """Success rates per partition, the seeds that failed (and why, where a run raised),
    and the oracle's episode rate."""
    partitions, oracle_seconds, episodes = {}, 0.0, 0
    for partition in TASKS[task].levels:
        oracle_errors: dict[str, str] = {}
        text_errors: dict[str, str] = {}
        start = time.perf_counter()
        oracle_failed = [
            s for s in range(seeds) if not solved(lambda s=s, p=partition: simulate_episode(task, s, p).success, s, oracle_errors)
        ]
        oracle_seconds += time.perf_counter() - start
        episodes += seeds
        text_failed = [
            s for s in range(seeds) if not solved(lambda s=s, p=partition: solved_through_text(task, s, p), s, text_errors)
        ]
        partitions[partition] = {
            "oracle_success_pct": round(100 * (1 - len(oracle_failed) / seeds), 1),
            "text_success_pct": round(100 * (1 - len(text_failed) / seeds), 1),
            "oracle_failed_seeds": oracle_failed,
            "text_failed_seeds": text_failed,
            "oracle_errors": oracle_errors,
            "text_errors": text_errors,
        }
    return {
        "partitions": partitions,
        "seconds_per_episode": round(oracle_seconds / episodes, 4),
        "episodes_per_second": round(episodes / oracle_seconds, 2),
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=50)
    parser.add_argument("--tasks", help="comma-separated task names (default: every registered task)")
    parser.add_argument("--out", type=Path)
    args = parser.parse_args()
    names = sorted(TASKS) if not args.tasks else [t.strip() for t in args.tasks.split(",") if t.strip()]
    unknown = [t for t in names if t not in TASKS]
    if unknown:
        parser.error(f"unknown tasks {', '.join(unknown)}; known: {', '.join(sorted(TASKS))}")
    if args.seeds < 1:
        parser.error("--seeds must be positive")
    tasks = {}
    for name in names:
        tasks[name] = measure_task(name, args.seeds)
        for partition, row in tasks[name]["partitions"].items():
            oracle, text = row["oracle_success_pct"], row["text_success_pct"]
            print(f"{name:32s} {partition}  oracle {oracle:5.1f} %  text {text:5.1f} %", flush=True)
    below = [
        f"{name} {partition}"
        for name, result in tasks.items()
        for partition, row in result["partitions"].items()
        if row["oracle_success_pct"] < ORACLE_TARGET or row["text_success_pct"] < TEXT_TARGET
    ]
    result = {
        "seeds": args.seeds,
        "targets": {"oracle_success_pct_at_least": ORACLE_TARGET, "text_success_pct_at_least": TEXT_TARGET, "below": below},
        "tasks": tasks,
    }
    write_result("tasks", result, args.out)


if __name__ == "__main__":
    main()
