"""A dataset added from this file alone, as a plugin adds one: its spec (generator, checker,
role, the mixtures it joins, its evaluation dialect) and one template pool, with no other
file touched. The stages the flow runs (annotate, generate, mix), `check`, the LLaVA
export, the command line's help, the Rerun audit and a closed-loop evaluation all take it.
Also: the shipped specs agree with what the rest of the package expects of them."""

from __future__ import annotations

import json
import re
from collections.abc import Iterable, Iterator
from dataclasses import replace
from pathlib import Path

import pytest
from rerun.chunk import RrdReader

from llara_data.audit import episode_root
from llara_data.config import DEFAULT_DATASETS, RunConfig, validate
from llara_data.datasets import registry
from llara_data.datasets.bc import PolicyState, build_query, generate_bc, name_reference
from llara_data.datasets.check import check_rows, check_warehouse
from llara_data.datasets.image_actions import COCO_SOURCE
from llara_data.datasets.inputs import EpisodeTables, Row, load_episodes
from llara_data.datasets.mixtures import configurations, write_mixtures
from llara_data.datasets.samples import Context
from llara_data.datasets.spec import DatasetSpec, Evaluation, Move
from llara_data.export.llava import export_llava
from llara_data.ids import episode_id
from llara_data.importers.coco import SOURCE
from llara_data.policy.loop import run_episode
from llara_data.policy.oracle import OraclePolicy
from llara_data.policy.prompting import dialect
from llara_data.record import write_episode
from llara_data.stages.audit import audit_warehouse
from llara_data.stages.generate import generate_unit
from llara_data.text.coordinates import front_norm_to_table
from llara_data.text.describe import Describer
from llara_data.text.formats import num
from llara_data.text.parse import ParseError
from llara_data.text.templates import DEFAULT_DIR, Templates
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.views import publish_views
from llara_data_cli import main
from tests.conftest import annotate_files, make_episode, registered_dataset

TOY = "toy_move"
POOL = {"placeholders": [], "templates": ["Say the next move as 'Move from (x, y) to (x, y), turning N.'"]}
MOVE = re.compile(r"Move from \((-?[\d.]+), (-?[\d.]+)\) to \((-?[\d.]+), (-?[\d.]+)\), turning (-?\d+)\.")


def write_toy(a: Row, _name: str | None) -> str:
    """One action in the toy's own words, at the front-image coordinates of the actions table."""
    (px, py), (qx, qy) = a["pick_xy"], a["place_xy"]
    return f"Move from ({num(px)}, {num(py)}) to ({num(qx)}, {num(qy)}), turning {a['rotation_deg']}."


def read_toy(answer: str) -> Move:
    found = MOVE.search(answer)
    if found is None:
        raise ParseError(f"no toy move in {answer[:80]!r}")
    px, py, qx, qy, turn = found.groups()
    return front_norm_to_table(float(px), float(py)), front_norm_to_table(float(qx), float(qy)), int(turn)


def query_toy(state: PolicyState, _describe: str, instruction: str | None) -> str:
    return build_query(state, name_reference, write_toy, instruction)


def generate_toy(episodes: Iterable[EpisodeTables], ctx: Context) -> Iterator[Row]:
    """One sample per action step: the task and the moves so far, and the next move."""
    return generate_bc(episodes, ctx, TOY, lambda state, text: query_toy(state, "names", text), write_toy, TOY, "", False)


def check_toy(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    expected = f"Step {row['step'] + 1}: {write_toy(ep.actions[row['step']], None)}"
    return [] if row["gpt"] == expected else [f"move {row['gpt']!r}, actions say {expected!r}"]


SPEC = DatasetSpec(
    name=TOY,
    generate=generate_toy,
    check=check_toy,
    summary="the next move in a test's own words",
    role="auxiliary",
    rank=1000,
    audit_rank=1000,
    pools=(TOY,),
    sources=(),  # no run generates it unless asked
    mixtures=("A", "B"),
    evaluation=Evaluation(query=query_toy, read=read_toy, write=write_toy, instruction_pool=TOY),
)


@pytest.fixture
def toy() -> Iterator[DatasetSpec]:
    with registered_dataset(SPEC):
        yield SPEC


def test_a_dataset_declared_in_one_module_runs_everywhere_datasets_go(toy, tmp_path: Path, capsys) -> None:
    templates = tmp_path / "templates"
    templates.mkdir()
    (templates / f"{TOY}.json").write_text(json.dumps(POOL))
    wh = tmp_path / "wh"
    eid = episode_id("sim", "visual_manipulation", "L1", 0)
    warehouse = Warehouse.at(wh)
    annotate_files([write_episode(make_episode(0), warehouse.mcap_path("visual_manipulation", eid))], warehouse, "p0", "run")

    # the registry and what reads it: config's validation, the help, the audit's order
    assert registry.generator(TOY) is generate_toy and TOY in registry.GENERATORS
    assert validate(RunConfig(datasets=(TOY,)), {"visual_manipulation": ("L1",)}, sorted(registry.GENERATORS)).datasets == (TOY,)
    assert registry.audit_order()[-1] == TOY and TOY not in DEFAULT_DATASETS + registry.import_defaults("vima")
    for command in (["run", "--help"], ["eval", "--help"]):
        with pytest.raises(SystemExit):
            main(command)
        assert TOY in capsys.readouterr().out, command

    samples, work = generate_unit(TOY, Warehouse.at(wh), {"p0": ""}, 0, "run", str(templates))
    (ep,) = load_episodes(Warehouse.at(wh), "p0")
    assert samples == len(ep.actions) == 2 and work.done == 1 and work.units[f"generate/{TOY}/p0"]["pools"] == [TOY]
    rows = read_table(Warehouse.at(wh), "conversations").to_pylist()
    assert {r["dataset"] for r in rows} == {TOY}
    assert sorted(r["gpt"] for r in rows) == [f"Step {k}: {write_toy(a, None)}" for k, a in enumerate(ep.actions, 1)]

    assert check_warehouse(Warehouse.at(wh)) == []
    wrong = {**rows[0], "gpt": "Step 1: Move from (0.000, 0.000) to (0.000, 0.000), turning 0."}
    (mismatch,) = check_rows([wrong], load_episodes(Warehouse.at(wh), "p0"))
    assert mismatch.dataset == TOY and "actions say" in mismatch.problem  # the toy's own checker ran

    # the mixtures its spec names, and only those
    generate_unit("inbc", Warehouse.at(wh), {"p0": ""}, 0, "run", None)
    assert configurations()["A"][0] == ("loc", "det", TOY) and TOY not in configurations()["C"][0]
    counts = write_mixtures(Warehouse.at(wh), 0, "run")
    mixed = read_table(Warehouse.at(wh), "mixtures").to_pylist()
    assert {r["config"] for r in mixed if r["dataset"] == TOY} == {"inbc+A", "inbc+B"} and counts["inbc+C"] == 2

    publish_views(Warehouse.at(wh))
    summary = export_llava(Warehouse.at(wh), TOY, tmp_path / "llava")
    records = json.loads((tmp_path / "llava" / "llava.json").read_text())
    assert summary.samples == len(records) == samples
    assert {r["conversations"][1]["value"] for r in records} == {r["gpt"] for r in rows}

    audit = audit_warehouse(Warehouse.at(wh), episode_ids=[eid], datasets=[TOY], out=tmp_path / "toy.rrd")
    assert audit.samples == {TOY: samples} and audit.datasets == [TOY]
    assert f"/{episode_root(eid)}/conversations/{TOY}" in set(RrdReader(audit.path).store().schema().entity_paths())


def test_a_dataset_declared_in_one_module_scores_a_policy_in_closed_loop(toy, tmp_path: Path) -> None:
    """The oracle answering in the toy's words, read back by the toy's own reader, solves the task."""
    (tmp_path / f"{TOY}.json").write_text(json.dumps(POOL))
    talk = dialect(TOY, templates=Templates(tmp_path))
    assert talk.describe == "names"
    result = run_episode(OraclePolicy(), talk, "visual_manipulation", "L1", 1_000_000_005)
    assert result.success and result.trace[0].answer.startswith("Step 1: Move from (")
    assert POOL["templates"][0] in result.trace[0].query
    with pytest.raises(ValueError, match="unknown dataset 'loc' for evaluation"):
        dialect("loc")  # a dataset without a dialect is no evaluation format


def test_a_second_dataset_of_the_same_name_is_refused(toy) -> None:
    with pytest.raises(ValueError, match="declared twice"):
        registry.register(SPEC)
    with pytest.raises(ValueError, match="without :"):
        registry.register(replace(SPEC, name="toy:move"))
    with pytest.raises(ValueError, match="unknown mixtures"):
        replace(SPEC, mixtures=("E",))
    with pytest.raises(ValueError, match="only an auxiliary dataset joins mixtures"):
        replace(SPEC, role="main")


def test_the_shipped_specs_are_complete_and_agree_with_the_package() -> None:
    specs = registry.specs()
    assert [s.name for s in specs if "sim" in s.sources] == list(registry.DATASETS) == list(DEFAULT_DATASETS)
    assert registry.MAIN_DATASETS == ("inbc", "dinbc", "dinbc_l")
    assert registry.import_defaults("coco") == ("loc", "det", "coco_rotation", "coco_put_on_top")
    assert registry.import_defaults("mcap") == registry.import_defaults("vima") == registry.DATASETS
    assert registry.eval_datasets() == ("inbc", "dinbc", "rt2", "rt2_image")
    assert sorted(registry.audit_order()) == sorted(s.name for s in specs)
    assert {name for _, (aux, _) in configurations().items() for name in aux} == {s.name for s in specs if s.mixtures}
    assert registry.FIRST_DATASETS >= {s.name for s in specs}  # a shipped dataset leaves run ids as they were
    shipped = Templates()
    for s in specs:
        assert s.module == f"llara_data.datasets.{s.name}", s.name  # one dataset per module
        for pool in s.pools + ((s.evaluation.instruction_pool,) if s.evaluation and s.evaluation.instruction_pool else ()):
            assert (DEFAULT_DIR / f"{pool}.json").is_file() and shipped.pool(pool).templates, (s.name, pool)
    assert COCO_SOURCE == SOURCE  # the episodes' source the COCO importer writes
