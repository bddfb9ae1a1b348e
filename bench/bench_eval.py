"""Issue 11 benchmark: closed-loop evaluation episodes per second with the oracle-text
policy, and its success per task and partition beside the oracle's own (the anchor: the
same seeds rolled out by `simulate_episode`, no text in between).

    python -m bench.bench_eval [--episodes 20] [--tasks all] [--partitions all] [--dataset inbc]

One process, no Prefect, no recording: the numbers are the loop's (reset, prompt images,
query, answer, parse, act, observe) and the commit of its rows.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from bench.common import peak_rss_mb, write_result
from llara_data.policy.evaluation import EvalConfig, evaluate, validate
from llara_data.policy.loop import eval_seeds
from llara_data.tasks.episode_loop import simulate_episode


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--episodes", type=int, default=20, help="per task and partition (default 20, as the paper)")
    parser.add_argument("--tasks", default="all")
    parser.add_argument("--partitions", default="all")
    parser.add_argument("--dataset", default="inbc")
    args = parser.parse_args()
    with tempfile.TemporaryDirectory(prefix="bench-eval-") as warehouse:
        config = validate(
            EvalConfig(
                tasks=tuple(args.tasks.split(",")),
                partitions=tuple(args.partitions.split(",")),
                episodes=args.episodes,
                dataset=args.dataset,
                warehouse=warehouse,
                record=0,
            )
        )
        start = time.perf_counter()
        report = evaluate(config)
        eval_s = time.perf_counter() - start
    start = time.perf_counter()
    anchor: dict[str, dict[str, float]] = {}
    for task, partition in config.units():
        solved = sum(simulate_episode(task, s, partition).success for s in eval_seeds(config.seed, config.episodes))
        anchor.setdefault(task, {})[partition] = 100.0 * solved / config.episodes
    anchor_s = time.perf_counter() - start
    table = report.table.to_dict()
    print(report.table.text())
    write_result(
        "eval",
        {
            "policy": "oracle-text",
            "dataset": config.dataset,
            "units": len(config.units()),
            "episodes": report.episodes,
            "seconds": round(eval_s, 2),
            "episodes_per_second": round(report.episodes / eval_s, 2),
            "oracle_rollout_episodes_per_second": round(report.episodes / anchor_s, 2),
            "solved": report.solved,
            "level_average": table["level_average"],
            "mean_of_levels": table["mean_of_levels"],
            "success_rate": {t: {p: c["rate"] for p, c in by_p.items()} for t, by_p in table["success"].items()},
            "oracle_success_rate": anchor,
            "peak_rss_mb": round(peak_rss_mb(), 1),
        },
    )


if __name__ == "__main__":
    main()
