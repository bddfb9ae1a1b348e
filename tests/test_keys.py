"""Keys that see every change: an edit to the code that makes a unit redoes that unit and
only that one; a library version that shapes episodes re-simulates them; a warehouse of a
newer layout is not written to.

Edits are real edits to a copy of the package's source, which the digests then read
(`version.SOURCE_ROOT`); the stages run on the installed code, as a user's would after an
edit that git has not seen.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from llara_data import version
from llara_data.record.mcap_reader import read_episode_meta
from llara_data.stages import units
from llara_data.stages.annotate import annotate_unit
from llara_data.stages.collect import collect_shard
from llara_data.stages.generate import generate_unit
from llara_data.stages.mix import mix_unit
from llara_data.stages.units import Work
from llara_data.stages.waves import Shard
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import FORMAT_VERSION, MANIFEST, WarehouseFormatError, load_manifest, load_units, writer_lock

TASKS = ("visual_manipulation", "rotate")
DATASETS = ("inbc", "loc", "rt2", "rt2_image", "spa")


@pytest.fixture
def source(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """A copy of the package's source that the digests read: edit it to edit the code."""
    copy = tmp_path / "src" / "llara_data"
    shutil.copytree(version.SOURCE_ROOT, copy, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(version, "SOURCE_ROOT", copy)
    return copy


def edit(path: Path) -> None:
    """An edit that changes no behaviour: what matters is that the file is different."""
    path.write_text(path.read_text() + "\n# edited, not committed\n")


def collect(warehouse: Path) -> dict[str, bool]:
    """task -> whether its one episode was simulated (not reused)."""
    return {task: collect_shard(Shard(task, "L1", 0, (0,)), Warehouse.at(warehouse)).attempts[0].simulated for task in TASKS}


def test_an_edited_task_module_resimulates_that_task_only(source: Path, tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    assert collect(warehouse) == {"visual_manipulation": True, "rotate": True}
    assert collect(warehouse) == {"visual_manipulation": False, "rotate": False}
    edit(source / "tasks" / "rotate.py")
    assert collect(warehouse) == {"visual_manipulation": False, "rotate": True}
    edit(source / "datasets" / "loc.py")  # not simulator code
    assert collect(warehouse) == {"visual_manipulation": False, "rotate": False}
    edit(source / "sim" / "world.py")  # every task's episodes run it
    assert collect(warehouse) == {"visual_manipulation": True, "rotate": True}


def test_a_changed_pillow_version_resimulates(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    warehouse = tmp_path / "wh"
    assert collect(warehouse) == {"visual_manipulation": True, "rotate": True}
    (path,) = (warehouse / "mcap" / "rotate").glob("*.mcap")
    recorded = read_episode_meta(path)["recorded"]
    assert recorded["Pillow"] == version.library_version("Pillow") and recorded["seed"] == "0"
    assert set(recorded) == {"key", "code", "task", "partition", "seed", *units.SIM_LIBRARIES}
    real = units.library_version
    monkeypatch.setattr(units, "library_version", lambda name: "0.0-test" if name == "Pillow" else real(name))
    assert collect(warehouse) == {"visual_manipulation": True, "rotate": True}
    assert read_episode_meta(path)["recorded"]["Pillow"] == "0.0-test"
    assert collect(warehouse) == {"visual_manipulation": False, "rotate": False}


def _generate(warehouse: Path, keys: dict[str, str]) -> dict[str, int]:
    """Generate every dataset over the shards and commit; dataset -> units done."""
    attempt, work, done = Attempt.new(Warehouse.at(warehouse)), Work(), {}
    for dataset in DATASETS:
        _, dataset_work = generate_unit(dataset, attempt, keys, 0, "run")
        done[dataset] = dataset_work.done
        work.add(dataset_work)
    mixed = mix_unit(attempt, 0, "run", work.units)[1]
    work.add(mixed)
    done["mix"] = mixed.done
    attempt.commit(units=work.units)
    return done


def test_an_uncommitted_edit_to_a_dataset_module_regenerates_that_dataset_only(source: Path, tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    attempts = collect_shard(Shard("visual_manipulation", "L1", 0, (0, 1)), Warehouse.at(warehouse)).attempts
    attempt = Attempt.new(Warehouse.at(warehouse))
    _, work = annotate_unit([a.path for a in attempts], attempt, "p0", "run", "llara")
    attempt.commit(units=work.units)
    keys = {"p0": work.units["annotate/p0"]["key"]}
    assert _generate(warehouse, keys) == dict.fromkeys((*DATASETS, "mix"), 1)
    assert _generate(warehouse, keys) == dict.fromkeys((*DATASETS, "mix"), 0)

    edit(source / "datasets" / "loc.py")
    assert _generate(warehouse, keys) == {"inbc": 0, "loc": 1, "rt2": 0, "rt2_image": 0, "spa": 0, "mix": 1}
    edit(source / "datasets" / "rt2.py")  # rt2_image writes its tokens with rt2's code
    assert _generate(warehouse, keys) == {"inbc": 0, "loc": 0, "rt2": 1, "rt2_image": 1, "spa": 0, "mix": 1}
    edit(source / "text" / "relations.py")  # spa's relations
    assert _generate(warehouse, keys) == {"inbc": 0, "loc": 0, "rt2": 0, "rt2_image": 0, "spa": 1, "mix": 1}

    recorded = load_units(Warehouse.at(warehouse))
    assert recorded["generate/loc/p0"]["code"] == units.dataset_code("llara_data.datasets.loc")
    assert recorded["generate/loc/p0"]["code"] != recorded["generate/inbc/p0"]["code"]
    assert recorded["annotate/p0"]["code"] == units.annotate_code()
    edit(source / "annotate" / "boxes.py")
    assert annotate_unit([a.path for a in attempts], Attempt.new(Warehouse.at(warehouse)), "p0", "run", "llara")[1].done == 1


def test_code_version_is_the_package_version_and_a_source_digest(source: Path) -> None:
    before = version.code_version()
    assert before.startswith(version.package_version() + "+src.") and len(before.rsplit(".", 1)[1]) == version.DIGEST_LENGTH
    edit(source / "warehouse" / "report.py")
    assert version.code_version() != before


def test_a_newer_warehouse_format_is_read_but_not_written(tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    Attempt.new(Warehouse.at(warehouse)).commit()
    document = json.loads((warehouse / MANIFEST).read_text())
    assert document["format_version"] == FORMAT_VERSION
    document["format_version"] = FORMAT_VERSION + 1
    (warehouse / MANIFEST).write_text(json.dumps(document))

    assert load_manifest(Warehouse.at(warehouse)) == document["tables"]  # reads what it can
    with pytest.raises(WarehouseFormatError) as refused:
        with writer_lock(Warehouse.at(warehouse)):
            pass
    message = str(refused.value)
    assert "\n" not in message and f"layout format {FORMAT_VERSION + 1}" in message and "upgrade llara-data" in message
    with pytest.raises(WarehouseFormatError):
        Attempt.new(Warehouse.at(warehouse)).commit()
    assert json.loads((warehouse / MANIFEST).read_text()) == document  # nothing was written
