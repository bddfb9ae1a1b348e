"""What the stages take in and commit, checked on hand-made episodes in a second each: only
solved episodes feed the datasets, the box convention is part of an annotation's key, and a
failed run commits its `runs` row and nothing else."""

from __future__ import annotations

from dataclasses import replace
from datetime import UTC, datetime
from pathlib import Path

from llara_data.config import RunConfig
from llara_data.ids import episode_id
from llara_data.record import write_episode
from llara_data.stages.annotate import annotate_unit
from llara_data.stages.generate import generate_unit
from llara_data.stages.plan import Plan
from llara_data.stages.publish import publish_run
from llara_data.stages.summary import FAILED, RunSummary
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from tests.conftest import annotate_files, make_episode

TASK = "visual_manipulation"


def _recorded(warehouse: Warehouse, *episodes) -> list[str]:
    return [str(write_episode(e, warehouse.mcap_path(TASK, episode_id("sim", TASK, "L1", e.seed)))) for e in episodes]


def test_only_solved_episodes_feed_the_datasets(tmp_path: Path) -> None:
    warehouse = Warehouse.at(tmp_path)
    solved, unsolved = make_episode(0), replace(make_episode(1), success=False)
    annotate_files(_recorded(warehouse, solved, unsolved), warehouse, "p0", "run")
    assert sorted(read_table(warehouse, "episodes")["success"].to_pylist()) == [False, True]  # both recorded
    for dataset in ("inbc", "loc"):
        samples, _ = generate_unit(dataset, warehouse, {"p0": "k"}, 0, "run", None)
        assert samples > 0
    fed = set(read_table(warehouse, "conversations")["episode_id"].to_pylist())
    assert fed == {episode_id("sim", TASK, "L1", 0)}


def test_the_box_convention_is_part_of_the_annotate_key(tmp_path: Path) -> None:
    warehouse = Warehouse.at(tmp_path)
    paths = _recorded(warehouse, make_episode(0))
    a1 = Attempt(warehouse, "a1")
    _, first = annotate_unit(paths, a1, "p0", "run", "llara")
    a1.commit(None, first.units)
    _, again = annotate_unit(paths, Attempt(warehouse, "a2"), "p0", "run", "llara")
    _, other = annotate_unit(paths, Attempt(warehouse, "a3"), "p0", "run", "exact")
    assert (again.skipped, again.done) == (1, 0)  # the same files and convention: kept
    assert (other.skipped, other.done) == (0, 1)  # another convention makes other boxes: redone
    assert other.units["annotate/p0"]["key"] != first.units["annotate/p0"]["key"]


def test_a_failed_run_commits_its_runs_row_and_nothing_else(tmp_path: Path) -> None:
    warehouse = Warehouse.at(tmp_path)
    attempt = Attempt(warehouse, "a1")
    annotate_files(_recorded(warehouse, make_episode(0)), attempt, "p0", "run")
    assert attempt.files("episodes")  # what the run wrote before it failed
    now, config = datetime.now(UTC), RunConfig()
    failed = RunSummary.of(Plan.of(config), warehouse).failed()
    publish_run(attempt, config, now, now, failed, {})
    runs = read_table(warehouse, "runs").to_pylist()
    assert [(r["run_id"], r["status"]) for r in runs] == [(config.run_id, FAILED)]
    for table in ("episodes", "objects", "frames", "boxes", "actions", "rejects"):
        assert read_table(warehouse, table).num_rows == 0, table
        assert not attempt.files(table), table  # and its files are gone
