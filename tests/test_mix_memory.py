"""Mix in memory that does not grow with Python objects per sample (issue 17): mixtures are
built and written as Arrow tables, one config at a time."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa

from llara_data.datasets.mixtures import configurations, mixtures
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.tables import SCHEMAS
from tests.conftest import table_index


def _index() -> pa.Table:
    rows = [(f"inbc-{i:02d}", "inbc", "") for i in range(5)]
    rows += [(f"{d}-{i:02d}", d, "*" if i % 3 else "ref") for d in ("loc", "det", "act", "fut", "spa", "temp") for i in range(9)]
    rows.reverse()
    return pa.table({name: [r[k] for r in rows] for k, name in enumerate(("sample_id", "dataset", "variant"))})


def test_mixtures_come_one_config_per_arrow_table_and_write_as_their_rows(tmp_path: Path) -> None:
    tables = mixtures(table_index(_index()), 3, "run")
    first = next(tables)  # an iterator: each config is built when asked for, not all at once
    seen = [first, *tables]
    configs = configurations()
    assert [t["config"][0].as_py() for t in seen] == [f"inbc+{c}" for c in configs]
    for table, (aux, trajectory_only) in zip(seen, configs.values(), strict=True):
        assert table.schema == SCHEMAS["mixtures"] and set(table["config"].to_pylist()) == {table["config"][0].as_py()}
        datasets = table["dataset"].to_pylist()
        assert datasets == ["inbc"] * 5 + [d for d in aux for _ in range(datasets.count(d))]
        ids = table["sample_id"].to_pylist()
        for d in ("inbc", *aux):
            part = [s for s, name in zip(ids, datasets, strict=True) if name == d]
            assert part == sorted(part) and 0 < len(part) <= 5, d
        assert set(table["run_id"].to_pylist()) == {"run"}
        if trajectory_only:
            assert all(int(s[-2:]) % 3 for s, d in zip(ids, datasets, strict=True) if d != "inbc")
    # the Arrow table is written as is: the same file as its rows make
    (a,) = write_rows(Warehouse.at(tmp_path / "a"), "mixtures", seen[-1], "mix")
    (b,) = write_rows(Warehouse.at(tmp_path / "b"), "mixtures", seen[-1].to_pylist(), "mix")
    assert Path(a).read_bytes() == Path(b).read_bytes()


def test_the_paper_configurations_come_from_the_auxiliary_datasets_specs() -> None:
    a, b, c = ("loc", "det"), ("loc", "det", "act", "fut"), ("loc", "det", "act", "fut", "spa")
    d = (*c, "temp")
    paper = {"A": (a, False), "B": (b, False), "C": (c, False), "D": (d, False), "A*": (a, True), "D*": (d, True)}
    assert configurations() == paper
