"""VIMA-0.8k/8k/80k-style subsets reach the generate stage: a run's `subset` generates from
the subset's episodes alone, drawn over all the run's shards with the quotas of
`datasets.subsets`, and is part of each shard's key, so changing it regenerates."""

from __future__ import annotations

from collections import Counter
from dataclasses import replace
from pathlib import Path

import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.config import ConfigError, RunConfig, validate
from llara_data.datasets import registry, subsets
from llara_data.datasets.subsets import quotas, select_episodes
from llara_data.stages.generate import generate_unit
from llara_data.stages.units import Work
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table, write_rows
from tests.conftest import make_episode

PARTS = {"p0": {"a": 4, "b": 4}, "p1": {"c": 2}}  # shard -> task -> episodes
KEYS = dict.fromkeys(PARTS, "annotated")


@pytest.fixture
def warehouse(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """Ten solved two-step episodes of three tasks over two shards; the subsets scaled down
    to fit them (the same draw as the paper-sized ones)."""
    monkeypatch.setitem(subsets.SUBSETS, "0.8k", 2)
    monkeypatch.setitem(subsets.SUBSETS, "8k", 5)
    monkeypatch.setitem(subsets.SUBSETS, "80k", 4)
    for part, tasks in PARTS.items():
        tables: dict[str, list[dict]] = {}
        for task, n in tasks.items():
            for seed in range(n):
                episode = replace(make_episode(seed), task=task)
                for name, rows in episode_rows(episode, f"{task}-{seed}", f"{task}-{seed}.mcap").items():
                    tables.setdefault(name, []).extend(rows)
        for name, rows in tables.items():
            write_rows(Warehouse.at(tmp_path), name, rows, part)
    return tmp_path


def _run(warehouse: Path, subset: str | None) -> tuple[Work, dict[str, int]]:
    """inbc over both shards, committed; the work and the samples per episode."""
    attempt = Attempt.new(Warehouse.at(warehouse))
    _, work = generate_unit("inbc", attempt, KEYS, 0, "run", subset=subset)
    attempt.commit(units=work.units)
    return work, dict(Counter(read_table(Warehouse.at(warehouse), "conversations")["episode_id"].to_pylist()))


def test_a_subset_generates_from_its_episodes_only_with_the_quotas(warehouse: Path) -> None:
    work, everything = _run(warehouse, None)
    assert work.done == 2 and len(everything) == 10 and set(everything.values()) == {2}

    work, by_episode = _run(warehouse, "8k")
    solved = [(f"{task}-{seed}", task) for tasks in PARTS.values() for task, n in tasks.items() for seed in range(n)]
    assert sorted(by_episode) == select_episodes(solved, 5, seed=0)
    assert Counter(e.split("-")[0] for e in by_episode) == quotas({"a": 4, "b": 4, "c": 2}, 5) == {"a": 2, "b": 2, "c": 1}
    assert work.done == 2  # the subset is in every shard's key
    assert _run(warehouse, "8k")[0].skipped == 2  # unchanged: nothing to redo
    work, fewer = _run(warehouse, "80k")  # one episode of b fewer: shard p1 keeps its episode, and is skipped
    assert Counter(e.split("-")[0] for e in fewer) == quotas({"a": 4, "b": 4, "c": 2}, 4) == {"a": 2, "b": 1, "c": 1}
    assert set(fewer) < set(by_episode) and (work.done, work.skipped) == (1, 1)

    work, smaller = _run(warehouse, "0.8k")
    assert work.done == 2 and set(smaller) < set(by_episode) and "c-0" not in smaller and "c-1" not in smaller
    assert Counter(e.split("-")[0] for e in smaller) == {"a": 1, "b": 1}  # shard p1 now holds no samples

    assert _run(warehouse, None)[1] == everything


def test_the_subset_setting_is_checked_and_decides_the_run_id() -> None:
    tasks, datasets = {"visual_manipulation": ("L1",)}, list(registry.GENERATORS)
    assert validate(RunConfig(subset="8k"), tasks, datasets).subset == "8k"  # the schema knows the subsets
    with pytest.raises(ConfigError, match=r"^unknown subset '5k'; use one of 0\.8k, 8k, 80k$"):
        RunConfig.from_settings({"subset": "5k"})
    assert len({RunConfig().run_id, RunConfig(subset="8k").run_id, RunConfig(subset="80k").run_id}) == 3
