"""Episode subsets like the paper's VIMA-0.8k, 8k and 80k: uniform over tasks, seeded.

Each task's episodes are taken in one seeded permutation of their sorted ids, and the
quota is dealt out one episode at a time, round-robin over the tasks in name order,
skipping a task that has run out. So every task gets the same share (within one) unless
it has fewer episodes, and a smaller subset is always contained in a larger one with the
same seed (VIMA-0.8k in VIMA-8k in VIMA-80k). A run's `subset` ("0.8k", "8k", "80k")
draws one over the solved episodes of its shards (`subset_by_part`), and generates from
those alone.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Iterable

import numpy as np

from llara_data.datasets.inputs import ShardReader
from llara_data.ids import stable_seed

SUBSETS: dict[str, int] = {"0.8k": 800, "8k": 8_000, "80k": 80_000}  # VIMA-0.8k, VIMA-8k, VIMA-80k


def quotas(sizes: dict[str, int], n: int) -> dict[str, int]:
    """Episodes per task for a subset of `n`: as even as the tasks' sizes allow."""
    counts = dict.fromkeys(sizes, 0)
    left = min(n, sum(sizes.values()))
    while left:
        open_tasks = [t for t in sorted(sizes) if counts[t] < sizes[t]]
        share = max(1, left // len(open_tasks))
        for task in open_tasks:
            take = min(share, sizes[task] - counts[task], left)
            counts[task] += take
            left -= take
            if not left:
                break
    return counts


def select_episodes(episodes: Iterable[tuple[str, str]], n: int | str, seed: int) -> list[str]:
    """Ids of a subset of `n` episodes (a count, or a name in `SUBSETS`) from
    (episode_id, task) pairs, sorted."""
    size = SUBSETS[n] if isinstance(n, str) else n
    if size < 0:
        raise ValueError(f"a subset needs a non-negative size, got {size}")
    by_task: dict[str, list[str]] = defaultdict(list)
    for episode_id, task in episodes:
        by_task[task].append(episode_id)
    chosen: list[str] = []
    for task, count in quotas({t: len(ids) for t, ids in by_task.items()}, size).items():
        ids = np.array(sorted(by_task[task]), dtype=object)
        order = np.random.default_rng(stable_seed(seed, "subset", task)).permutation(len(ids))
        chosen.extend(ids[order[:count]])
    return sorted(chosen)


def subset_by_part(reader: ShardReader, parts: Iterable[str], name: str, seed: int) -> dict[str, frozenset[str]]:
    """Subset `name`'s episode ids, shard by shard, drawn over the solved episodes of all
    of `parts` at once (only their episodes table is read)."""
    solved: dict[str, list[tuple[str, str]]] = {}
    for part in parts:
        rows = reader.rows("episodes", part, ["episode_id", "task", "success"])
        solved[part] = [(r["episode_id"], r["task"]) for r in rows if r["success"]]
    chosen = set(select_episodes([e for episodes in solved.values() for e in episodes], name, seed))
    return {part: frozenset(e for e, _ in episodes if e in chosen) for part, episodes in solved.items()}
