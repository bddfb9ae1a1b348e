"""A dataset added from this file alone: its spec (generator, checker, pool) registered in
the registry, then the stages the flow runs (annotate, generate), `check`, the LLaVA export
and the Rerun audit all take it, with no other file touched. Also: the shipped specs agree
with what the rest of the package expects of them."""

from __future__ import annotations

import json
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from llara_data.audit import episode_root
from llara_data.config import DEFAULT_DATASETS, RunConfig, validate
from llara_data.datasets import registry
from llara_data.datasets.check import check_rows, check_warehouse
from llara_data.datasets.image_actions import COCO_SOURCE
from llara_data.datasets.inputs import EpisodeTables, Row, load_episodes
from llara_data.datasets.samples import Context, conversation, sid_of, variant_of
from llara_data.datasets.spec import DatasetSpec
from llara_data.export.llava import export_llava
from llara_data.ids import episode_id
from llara_data.importers.coco import SOURCE
from llara_data.record import write_episode
from llara_data.stages.annotate import annotate_shard
from llara_data.stages.audit import audit_warehouse
from llara_data.stages.generate import generate_unit
from llara_data.text.describe import Describer
from llara_data.text.templates import DEFAULT_DIR, Templates
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.views import publish_views
from tests.conftest import make_episode

TOY = "toy_count"
POOL = {"placeholders": [], "templates": ["How many objects does the image show?", "Count the objects in the image."]}


def _answer(n: int) -> str:
    return f"There are {n} objects."


def generate_toy(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One sample per front image with an object: how many objects it shows."""
    for ep in episodes:
        for frame in ep.image_frames():
            sid = sid_of(TOY, ep, frame)
            template_id, query = ctx.template(TOY, ctx.draw(sid))
            yield conversation(ctx, TOY, ep, frame, sid, query, _answer(len(ep.boxes_in(frame))), variant_of(frame), template_id)


def check_toy(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    expected = _answer(len(ep.boxes_in(row["frame"])))
    return [] if row["gpt"] == expected else [f"count {row['gpt']!r}, boxes say {expected!r}"]


SPEC = DatasetSpec(
    name=TOY,
    generate=generate_toy,
    check=check_toy,
    summary="how many objects the image shows (a test's dataset)",
    role="auxiliary",
    rank=1000,
    audit_rank=1000,
    pools=(TOY,),
    sources=(),  # no run generates it unless asked
)


@pytest.fixture
def toy() -> Iterator[DatasetSpec]:
    registry.register(SPEC)
    try:
        yield SPEC
    finally:
        registry.unregister(TOY)


def test_a_dataset_registered_from_a_test_runs_through_generate_check_export_and_audit(toy, tmp_path: Path) -> None:
    templates = tmp_path / "templates"
    templates.mkdir()
    (templates / f"{TOY}.json").write_text(json.dumps(POOL))
    wh = tmp_path / "wh"
    eid = episode_id("sim", "visual_manipulation", "L1", 0)
    warehouse = Warehouse.at(wh)
    annotate_shard([write_episode(make_episode(0), warehouse.mcap_path("visual_manipulation", eid))], warehouse, "p0", "run")

    # the registry and what reads it: config's validation, the help, the audit's order
    assert registry.generator(TOY) is generate_toy and TOY in registry.GENERATORS
    assert validate(RunConfig(datasets=(TOY,)), {"visual_manipulation": ("L1",)}, sorted(registry.GENERATORS)).datasets == (TOY,)
    assert any(line.split() == [TOY, *SPEC.summary.split()] for line in registry.help_lines())
    assert registry.audit_order()[-1] == TOY and TOY not in DEFAULT_DATASETS + registry.import_defaults("vima")

    samples, work = generate_unit(TOY, Warehouse.at(wh), {"p0": ""}, 0, "run", str(templates))
    (ep,) = load_episodes(Warehouse.at(wh), "p0")
    assert samples == len(ep.image_frames()) == 5 and work.done == 1 and work.units[f"generate/{TOY}/p0"]["pools"] == [TOY]
    rows = read_table(Warehouse.at(wh), "conversations").to_pylist()
    assert {r["dataset"] for r in rows} == {TOY}
    assert sorted((r["frame"], r["gpt"]) for r in rows) == sorted((f, _answer(len(ep.boxes_in(f)))) for f in ep.image_frames())
    assert {r["human"].split("\n")[1] for r in rows} <= set(POOL["templates"])

    assert check_warehouse(Warehouse.at(wh)) == []
    wrong = {**rows[0], "gpt": _answer(9)}
    (mismatch,) = check_rows([wrong], load_episodes(Warehouse.at(wh), "p0"))
    assert mismatch.dataset == TOY and "boxes say" in mismatch.problem  # the toy's own checker ran

    publish_views(Warehouse.at(wh))
    summary = export_llava(Warehouse.at(wh), TOY, tmp_path / "llava")
    records = json.loads((tmp_path / "llava" / "llava.json").read_text())
    assert summary.samples == len(records) == samples
    assert {r["conversations"][1]["value"] for r in records} == {r["gpt"] for r in rows}

    audit = audit_warehouse(Warehouse.at(wh), episode_ids=[eid], datasets=[TOY], out=tmp_path / "toy.rrd")
    assert audit.samples == {TOY: samples} and audit.datasets == [TOY]
    assert f"/{episode_root(eid)}/conversations/{TOY}" in set(RrdReader(audit.path).store().schema().entity_paths())


def test_a_second_dataset_of_the_same_name_is_refused(toy) -> None:
    with pytest.raises(ValueError, match="declared twice"):
        registry.register(SPEC)
    with pytest.raises(ValueError, match="without :"):
        registry.register(replace(SPEC, name="toy:count"))


def test_the_shipped_specs_are_complete_and_agree_with_the_package() -> None:
    specs = registry.specs()
    assert [s.name for s in specs if "sim" in s.sources] == list(registry.DATASETS) == list(DEFAULT_DATASETS)
    assert len(registry.DATASETS) == 11 and registry.MAIN_DATASETS == ("inbc", "dinbc", "dinbc_l")
    assert registry.import_defaults("coco") == ("loc", "det", "coco_rotation", "coco_put_on_top")
    assert registry.import_defaults("mcap") == registry.import_defaults("vima") == registry.DATASETS
    assert sorted(registry.audit_order()) == sorted(s.name for s in specs)
    shipped = Templates()
    for s in specs:
        assert s.module == f"llara_data.datasets.{s.name}", s.name  # one dataset per module
        for pool in s.pools:
            assert (DEFAULT_DIR / f"{pool}.json").is_file() and shipped.pool(pool).templates, (s.name, pool)
    assert COCO_SOURCE == SOURCE  # the episodes' source the COCO importer writes
