"""What keeps a run's peak memory flat in its number of episodes (issue 17): the worker
processes end with the last stage that uses them, and the audit reads only the rows of the
episodes it records."""

from __future__ import annotations

import pyarrow as pa
import pyarrow.compute as pc
import pytest

import llara_data_flows.pipeline as pipeline
from llara_data import workers
from llara_data.config import RunConfig
from llara_data.stages import audit as audit_stage
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table


@pytest.fixture(scope="module")
def two_worker_run(harness, tmp_path_factory) -> tuple[RunConfig, dict[str, object]]:
    """A small run on two worker processes, noting whether they were alive when the mix ran."""
    seen: dict[str, object] = {}
    mix_unit = pipeline.mix_unit

    def noting_mix(*args: object) -> object:
        seen["pool during mix"] = workers._pool
        return mix_unit(*args)

    warehouse = tmp_path_factory.mktemp("wh")
    tasks = ("visual_manipulation", "rotate")
    config = RunConfig(tasks=tasks, episodes_per_task=2, seed=3, audit_episodes=2, warehouse=str(warehouse), workers=2)
    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(pipeline, "mix_unit", noting_mix)
        summary = pipeline.run_pipeline(config)
    seen["summary"] = summary
    return config, seen


def test_the_worker_processes_have_ended_when_the_mix_runs(two_worker_run) -> None:
    _, seen = two_worker_run
    assert "pool during mix" in seen and seen["pool during mix"] is None
    assert seen["summary"].mixtures > 0


def test_the_audit_reads_the_same_rows_file_by_file(two_worker_run) -> None:
    config, seen = two_worker_run
    ids = seen["summary"].audited
    assert len(ids) == 2
    wanted = pa.array(ids, pa.string())
    for name in ("conversations", "boxes", "actions"):
        whole = read_table(Warehouse.at(config.warehouse), name)
        expected = whole.filter(pc.is_in(whole["episode_id"], value_set=wanted))
        assert expected.num_rows and expected.num_rows < whole.num_rows, name
        assert audit_stage._read_of(Warehouse.at(config.warehouse), name, episode_ids=ids).equals(expected), name
    present = audit_stage._read_of(Warehouse.at(config.warehouse), "conversations", ["dataset"])
    assert present.column_names == ["dataset"]
    every = read_table(Warehouse.at(config.warehouse), "conversations")["dataset"].to_pylist()
    assert set(present["dataset"].to_pylist()) == set(every)
