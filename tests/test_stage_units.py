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
from llara_data.stages.publish import FAILED, publish_run
from llara_data.warehouse.layout import mcap_path
from llara_data.warehouse.manifest import attempt_files, commit
from llara_data.warehouse.parquet import read_table
from tests.conftest import annotate_files, make_episode

TASK = "visual_manipulation"


def _recorded(warehouse: Path, *episodes) -> list[str]:
    return [str(write_episode(e, mcap_path(warehouse, TASK, episode_id("sim", TASK, "L1", e.seed)))) for e in episodes]


def test_only_solved_episodes_feed_the_datasets(tmp_path: Path) -> None:
    solved, unsolved = make_episode(0), replace(make_episode(1), success=False)
    annotate_files(_recorded(tmp_path, solved, unsolved), tmp_path, "p0", "run")
    assert sorted(read_table(tmp_path, "episodes")["success"].to_pylist()) == [False, True]  # both recorded
    for dataset in ("inbc", "loc"):
        samples, _ = generate_unit(dataset, tmp_path, {"p0": "k"}, 0, "run", None)
        assert samples > 0
    fed = set(read_table(tmp_path, "conversations")["episode_id"].to_pylist())
    assert fed == {episode_id("sim", TASK, "L1", 0)}


def test_the_box_convention_is_part_of_the_annotate_key(tmp_path: Path) -> None:
    paths = _recorded(tmp_path, make_episode(0))
    _, first = annotate_unit(paths, tmp_path, "p0", "run", "llara", "a1")
    commit(tmp_path, "a1", None, first.units)
    _, again = annotate_unit(paths, tmp_path, "p0", "run", "llara", "a2")
    _, other = annotate_unit(paths, tmp_path, "p0", "run", "exact", "a3")
    assert (again.skipped, again.done) == (1, 0)  # the same files and convention: kept
    assert (other.skipped, other.done) == (0, 1)  # another convention makes other boxes: redone
    assert other.units["annotate/p0"]["key"] != first.units["annotate/p0"]["key"]


def test_a_failed_run_commits_its_runs_row_and_nothing_else(tmp_path: Path) -> None:
    attempt = "a1"
    annotate_files(_recorded(tmp_path, make_episode(0)), tmp_path, "p0", "run", attempt=attempt)
    assert attempt_files(tmp_path, "episodes", attempt)  # what the run wrote before it failed
    now = datetime.now(UTC)
    publish_run(tmp_path, RunConfig(), attempt, now, now, FAILED, {"episodes": 1})
    runs = read_table(tmp_path, "runs").to_pylist()
    assert [(r["run_id"], r["status"]) for r in runs] == [(RunConfig().run_id, FAILED)]
    for table in ("episodes", "objects", "frames", "boxes", "actions", "rejects"):
        assert read_table(tmp_path, table).num_rows == 0, table
        assert not attempt_files(tmp_path, table, attempt), table  # and its files are gone
