"""End to end: the real Prefect flow on a temporary server, real MCAP, Parquet, DuckDB, Rerun."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from llara_data.config import RunConfig
from llara_data.datasets.check import check_warehouse
from llara_data.datasets.registry import DATASETS
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.sql import query
from llara_data_flows.pipeline import run_pipeline

RERUN = Path(sys.executable).with_name("rerun")


@pytest.fixture(scope="module")
def run(harness, tmp_path_factory) -> tuple[RunConfig, dict]:
    warehouse = tmp_path_factory.mktemp("wh")
    config = RunConfig(episodes_per_task=3, seed=5, audit_episodes=2, warehouse=str(warehouse), workers=1)
    return config, run_pipeline(config)


def test_every_dataset_is_queryable_with_samples(run) -> None:
    config, summary = run
    columns, rows = query(Warehouse.at(config.warehouse), "SELECT dataset, count(*) FROM conversations GROUP BY 1 ORDER BY 1")
    counts = dict(rows)
    assert set(counts) == set(DATASETS) and all(counts.values())
    assert counts == summary.samples
    assert query(Warehouse.at(config.warehouse), "SELECT count(*) FROM episodes")[1] == [(3,)]
    assert query(Warehouse.at(config.warehouse), "SELECT status FROM runs")[1] == [("completed",)]


def test_every_answer_agrees_with_the_tables_and_mixtures_exist(run) -> None:
    config, _ = run
    assert check_warehouse(Warehouse.at(Path(config.warehouse))) == []
    configs = dict(query(Warehouse.at(config.warehouse), "SELECT config, count(*) FROM mixtures GROUP BY 1")[1])
    assert {"inbc+A", "inbc+D", "inbc+D*", "dinbc+B", "dinbc_l+C", "dinbc+A*"} <= set(configs)
    assert all(configs.values())


def test_every_mcap_passes_rerun_check(run) -> None:
    config, _ = run
    files = sorted(Path(config.warehouse).rglob("*.mcap"))
    assert len(files) == 3
    for path in files:
        result = subprocess.run([RERUN, "mcap", "check", str(path)], capture_output=True, text=True)
        assert result.returncode == 0, result.stdout + result.stderr


def test_the_audit_recording_verifies(run) -> None:
    _, summary = run
    assert len(summary.audited) == 2
    result = subprocess.run([RERUN, "rrd", "verify", summary.recording], capture_output=True, text=True)
    assert result.returncode == 0, result.stdout + result.stderr


def test_every_pick_point_lies_in_the_moved_objects_front_box(run) -> None:
    config, _ = run
    _, rows = query(
        Warehouse.at(Path(config.warehouse)),
        """SELECT a.pick_xy, b.x1, b.y1, b.x2, b.y2 FROM actions a
           JOIN boxes b ON b.episode_id = a.episode_id AND b.frame = CAST(a.step AS VARCHAR)
                       AND b.view = 'front' AND b.object_id = a.moved_object_id""",
    )
    n_actions = query(Warehouse.at(config.warehouse), "SELECT count(*) FROM actions")[1][0][0]
    assert n_actions >= 3 and len(rows) == n_actions
    for (u, v), x1, y1, x2, y2 in rows:
        assert x1 <= u * 256 <= x2 and y1 <= v * 128 <= y2


def test_the_same_configuration_again_adds_no_rows_and_changes_none(run, harness) -> None:
    config, _ = run
    warehouse = Path(config.warehouse)
    before = {name: read_table(Warehouse.at(warehouse), name) for name in ("episodes", "boxes", "actions", "conversations")}
    run_pipeline(config)
    for name, table in before.items():
        assert read_table(Warehouse.at(warehouse), name).equals(table), name
    assert query(Warehouse.at(warehouse), "SELECT count(*) FROM runs")[1] == [(2,)]


def test_frames_hold_images_in_the_hugging_face_layout(run) -> None:
    config, _ = run
    (part,) = list((Path(config.warehouse) / "frames").glob("*.parquet"))[:1]
    image = pq.read_table(part).column("image")[0].as_py()
    assert image["bytes"].startswith(b"\x89PNG") and image["path"].endswith(".png")


@pytest.mark.parametrize("runner", ["local", "dask"])
def test_worker_processes_and_a_dask_cluster_of_two_give_the_same_rows_as_one_worker(run, harness, tmp_path, runner: str) -> None:
    config, _ = run
    other = RunConfig(**{**config.__dict__, "warehouse": str(tmp_path), "workers": 2, "runner": runner, "audit_episodes": 0})
    run_pipeline(other)
    for name in ("boxes", "actions", "conversations"):
        assert read_table(Warehouse.at(tmp_path), name).equals(read_table(Warehouse.at(Path(config.warehouse)), name)), name


def test_a_warehouse_at_an_fsspec_url_gets_the_same_rows(run, harness, tmp_path, tmp_path_factory, monkeypatch) -> None:
    """`memory://` stands for an object store (no rename, no flock, reached only through
    fsspec); one worker, so the flow's tasks share the process that holds it."""
    from llara_data import storage
    from llara_data.export.llava import export_llava
    from llara_data.warehouse.report import composition

    monkeypatch.chdir(tmp_path)
    config, _ = run
    url = f"memory://llara-e2e-{tmp_path.name}/warehouse"
    remote = RunConfig(**{**config.__dict__, "warehouse": url, "workers": 1, "audit_episodes": 1})
    summary = run_pipeline(remote)
    for name in ("frames", "boxes", "actions", "conversations", "mixtures"):
        assert read_table(Warehouse.at(url), name).equals(read_table(Warehouse.at(config.warehouse), name)), name
    episodes = read_table(Warehouse.at(url), "episodes")
    assert episodes.equals(read_table(Warehouse.at(config.warehouse), "episodes"))  # paths relative to the root, so equal too
    assert all(p.startswith("mcap/") for p in episodes.column("mcap_path").to_pylist())  # relative to the root
    assert composition(Warehouse.at(url)) == composition(Warehouse.at(config.warehouse))
    assert check_warehouse(Warehouse.at(url)) == []
    recording = tmp_path_factory.mktemp("verify") / "remote-audit.rrd"  # a local copy, for `rerun rrd verify`
    recording.write_bytes(storage.read_bytes(summary.recording))
    verify = subprocess.run([RERUN, "rrd", "verify", str(recording)], capture_output=True, text=True)
    assert verify.returncode == 0, verify.stdout + verify.stderr
    exported = export_llava(Warehouse.at(url), "inbc", tmp_path / "remote")
    local = export_llava(Warehouse.at(config.warehouse), "inbc", tmp_path / "local")
    assert (exported.samples, exported.images) == (local.samples, local.images)
    assert (tmp_path / "remote" / "llava.json").read_text() == (tmp_path / "local" / "llava.json").read_text()
    again = run_pipeline(remote).work()
    assert (again["simulated"], again["annotated"], again["generated"], again["mixed"]) == (0, 0, 0, 0)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["local", "remote"]  # nothing of the warehouse on disk
