"""Every dataset from warehouse rows of a hand-built episode: shapes, options, determinism,
the inference prompt, mixtures, subsets and the answer check."""

from __future__ import annotations

import re
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.datasets import dinbc, dinbc_l, inbc, rt2, rt2_image
from llara_data.datasets.bc import state_at
from llara_data.datasets.check import check_warehouse
from llara_data.datasets.inputs import EpisodeTables, load_episodes
from llara_data.datasets.mixtures import configurations, mixtures, warehouse_index, write_mixtures
from llara_data.datasets.registry import DATASETS, GENERATORS
from llara_data.datasets.samples import Context, human
from llara_data.datasets.subsets import quotas, select_episodes
from llara_data.stages.generate import generate_unit
from llara_data.text.parse import SPATIAL_RE, parse_steps
from llara_data.text.rt2 import decode, decode_table
from llara_data.text.rt2 import parse_steps as token_steps
from llara_data.text.templates import Templates
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table, write_rows
from tests.conftest import BLOCK, OTHER, make_episode, table_index


def _write_part(warehouse: Path, part: str, seeds: list[int]) -> None:
    """One shard's tables: episode `ep<seed>` is the fixture episode with that seed."""
    tables: dict[str, list[dict]] = {}
    for seed in seeds:
        for name, table_rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            tables.setdefault(name, []).extend(table_rows)
    for name, table_rows in tables.items():
        write_rows(Warehouse.at(warehouse), name, table_rows, part)


@pytest.fixture
def tables(tmp_path: Path) -> list[EpisodeTables]:
    _write_part(tmp_path, "p0", [1])
    return load_episodes(Warehouse.at(tmp_path), "p0")


def _generate(name: str, tables: list[EpisodeTables], seed: int = 0) -> list[dict]:
    return list(GENERATORS[name](tables, Context(seed, "run")))


def test_actions_know_what_moved_from_simulator_or_masks(tables) -> None:
    (ep,) = tables
    assert [a["moved_object_id"] for a in ep.actions] == [BLOCK, OTHER]
    assert [a["moved_object_from"] for a in ep.actions] == ["simulator", "masks"]
    assert ep.actions[1]["rotation_deg"] == -90


def test_inbc_plans_every_remaining_step_with_history(tables) -> None:
    first, second = _generate("inbc", tables)
    assert first["human"].startswith("<image>\n<task>Put the <p>red block</p> into the <p>wooden bowl</p>.</task>\n")
    assert "You have finished" not in first["human"]
    assert first["gpt"].splitlines()[0].startswith("Step 1: Pick up the <p>red block</p> at <b>(")
    assert first["gpt"].splitlines()[1].startswith("Step 2: Pick up the <p>red block</p> at")
    assert "rotate <r>[-90]</r> degrees" in first["gpt"].splitlines()[1]
    assert second["human"].endswith("degrees, and drop it at <b>(" + first["gpt"].split("drop it at <b>(")[1].split("\n")[0])
    assert "You have finished: Step 1: Pick up the object at <b>(" in second["human"]
    assert second["gpt"].startswith("Step 2: ") and "\n" not in second["gpt"]
    assert (first["step"], second["step"]) == (0, 1) and first["images"] == ["ep1/front/0.png"]
    assert second["human"].count("<image>") == 1 and "/n" not in second["human"]


def test_ablation_variants_switch_history_and_planning_off(tables) -> None:
    default = _generate("inbc", tables)
    no_history = _generate("inbc:no-history", tables)
    single = _generate("dinbc:single-step", tables)
    assert {r["variant"] for r in no_history} == {"no-history"} and {r["variant"] for r in single} == {"single-step"}
    assert all("You have finished" not in r["human"] for r in no_history)
    assert [r["gpt"] for r in no_history] == [r["gpt"] for r in default]
    assert [len(r["gpt"].splitlines()) for r in single] == [1, 1] and "You have finished" in single[1]["human"]
    assert not {r["sample_id"] for r in no_history} & {r["sample_id"] for r in default}


@pytest.mark.parametrize("module", [inbc, dinbc, dinbc_l])
def test_the_inference_prompt_is_exactly_the_training_query(tables, module) -> None:
    (ep,) = tables
    rows = [r for r in _generate(module.NAME, tables) if r["variant"] == ""]
    for t, row in enumerate(rows):
        assert human(module.query(state_at(ep, t), inbc.instruction())) == row["human"]


def test_dinbc_writes_reference_boxes_and_dinbc_l_words(tables) -> None:
    (ep,) = tables
    d = _generate("dinbc", tables)[0]
    box = ep.boxes_in("dragged_obj")[0]
    assert f"<p>red block</p> at <b>({box['cx']:.3f}, {box['cy']:.3f}), {{{box['w']:.3f}, {box['h']:.3f}}}</b> into" in d["human"]
    rows = _generate("dinbc_l", tables)
    plans = [r for r in rows if r["variant"] == ""]
    described = [r for r in rows if r["variant"] == "describe"]
    assert len(plans) == 2 and sorted(r["frame"] for r in described) == ["base_obj", "dragged_obj"]
    task = re.search(r"<task>(.*)</task>", plans[0]["human"]).group(1)
    assert task.count("<ref>") == 2 and not re.search(r"\d", task) and "<b>" not in task
    assert described[0]["gpt"] in plans[0]["human"] and not re.search(r"\d", described[0]["gpt"])
    assert [r["gpt"] for r in plans] == [r["gpt"] for r in _generate("inbc", tables)]


def test_rt2_answers_in_tokens_and_decodes_back(tables) -> None:
    (ep,) = tables
    for module, decoder in ((rt2, decode_table), (rt2_image, decode)):
        first, second = _generate(module.NAME, tables)
        assert "Answer with actions" not in first["human"] and "You have finished: Step 1: 310" in second["human"]
        steps = token_steps(first["gpt"])
        assert [k for k, _ in steps] == [1, 2] and first["action_tokens"] == steps[0][1] + steps[1][1]
        assert all(31000 <= i <= 31255 for i in first["action_tokens"])
        pick, place, rotation = decoder(steps[1][1])
        a = ep.actions[1]
        want_pick, want_place = (a["pick_pos"], a["place_pos"]) if module is rt2 else (a["pick_xy"], a["place_xy"])
        span = (0.5, 1.0) if module is rt2 else (1.0, 1.0)  # metres per unit, x then y
        for got, want in ((pick, want_pick), (place, want_place)):
            assert abs(got[0] - want[0]) <= span[0] / 510 + 1e-9 and abs(got[1] - want[1]) <= span[1] / 510 + 1e-9
        assert abs(rotation - a["rotation_deg"]) <= 360 / 510
    described = _generate("rt2:d", tables)
    assert {r["variant"] for r in described} == {"d"} and "<b>(" in described[0]["human"]


def test_aux_datasets_cover_every_pair_and_frame(tables) -> None:
    (ep,) = tables
    frames = ep.image_frames()
    n_boxes = {f: len(ep.boxes_in(f)) for f in frames}
    assert len(_generate("loc", tables)) == sum(n_boxes.values()) == 3 * 3 + 2
    assert len(_generate("det", tables)) == len(frames) == 5
    spa = _generate("spa", tables)
    assert len(spa) == sum(n * (n - 1) for n in n_boxes.values()) == 3 * 6
    for r in spa:
        example = SPATIAL_RE.search(r["human"]).group(0) + "."
        assert example != r["gpt"] and r["variant"] == "*"
        assert example in {s["gpt"] for s in spa if s["frame"] == r["frame"]}
    temp = _generate("temp", tables)
    assert len(temp) == 2 * 6 and {r["frame"] for r in temp} == {"0", "1"}
    assert sum("does not change" in r["gpt"] for r in temp) == 4  # in each step, the pair that did not move
    act, fut = _generate("act", tables), _generate("fut", tables)
    assert [r["gpt"].split(" at ")[0] for r in act] == ["Pick up the <p>red block</p>"] * 2
    assert fut[0]["gpt"] == re.search(r"(<scene>.*</scene>)", act[0]["human"]).group(1)


def test_objects_with_the_same_name_stay_distinct(tables) -> None:
    step0 = [r for r in _generate("loc", tables) if r["frame"] == "0"]
    assert sum("<p>red block</p>" in r["gpt"] for r in step0) == 2
    det0 = next(r for r in _generate("det", tables) if r["frame"] == "0")
    assert det0["gpt"].count("<p>red block</p>") == 2


def test_every_generator_is_deterministic_with_unique_ids(tables) -> None:
    ids: set[str] = set()
    for name in GENERATORS:
        rows = _generate(name, tables, seed=3)
        assert rows == _generate(name, tables, seed=3), name
        assert all(r["dataset"] == name.partition(":")[0] for r in rows)
        new = {r["sample_id"] for r in rows}
        assert len(new) == len(rows) and not new & ids, name
        ids |= new
        for r in rows:
            assert r["human"].startswith("<image>\n") and "containig" not in r["human"] + r["gpt"]
    other_seed = [r["template_id"] for r in _generate("loc", tables, seed=4)]
    assert other_seed != [r["template_id"] for r in _generate("loc", tables, seed=3)]


def test_shipped_pools_are_ours_and_large_enough() -> None:
    templates = Templates()
    for name in ("loc", "det", "act", "fut", "spa", "temp", "dinbc_l"):
        pool = templates.pool(name).templates
        assert len(pool) >= 15 and len(set(pool)) == len(pool), name
    assert len(templates.pool("inbc").templates) == 1


def test_a_users_pool_replaces_only_its_own_file(tmp_path: Path, tables) -> None:
    (tmp_path / "loc.json").write_text('{"placeholders": ["object"], "templates": ["Where is {object}?"]}')
    ctx = Context(0, "run", Templates(tmp_path))
    rows = list(GENERATORS["loc"](tables, ctx))
    assert {r["human"].split("\n")[1] for r in rows} == {"Where is <p>red block</p>?", "Where is <p>wooden bowl</p>?"}
    assert len(list(GENERATORS["det"](tables, ctx))) == 5


@pytest.fixture
def warehouse(tmp_path: Path) -> Path:
    _write_part(tmp_path, "visual_manipulation-L1-000000", [0, 1])
    _write_part(tmp_path, "visual_manipulation-L1-000001", [2])
    parts = ["visual_manipulation-L1-000000", "visual_manipulation-L1-000001"]
    for name in [*DATASETS, "inbc:single-step", "rt2:d"]:
        generate_unit(name, Warehouse.at(tmp_path), dict.fromkeys(parts, ""), 0, "run", None)
    return tmp_path


def test_generated_warehouse_holds_every_dataset_and_checks_clean(warehouse: Path) -> None:
    conversations = read_table(Warehouse.at(warehouse), "conversations")
    assert set(conversations["dataset"].to_pylist()) == set(DATASETS)
    assert (warehouse / "conversations" / "dataset=inbc" / "part-visual_manipulation-L1-000000~single-step.parquet").exists()
    assert check_warehouse(Warehouse.at(warehouse)) == []


def test_check_finds_a_corrupted_answer(warehouse: Path) -> None:
    path = warehouse / "conversations" / "dataset=spa" / "part-visual_manipulation-L1-000000.parquet"
    table = pq.read_table(path, partitioning=None)
    rows = table.to_pylist()
    rows[3]["gpt"] = rows[3]["gpt"].replace("<e>0.", "<e>9.")
    pq.write_table(table.from_pylist(rows, schema=table.schema), path)
    path = warehouse / "conversations" / "dataset=inbc" / "part-visual_manipulation-L1-000001.parquet"
    table = pq.read_table(path, partitioning=None)
    rows = table.to_pylist()
    rows[0]["gpt"] = rows[0]["gpt"].replace("rotate <r>[-90]</r>", "rotate <r>[90]</r>")
    pq.write_table(table.from_pylist(rows, schema=table.schema), path)
    found = check_warehouse(Warehouse.at(warehouse))
    assert {(m.dataset, m.sample_id) for m in found} == {("spa", rows_id(warehouse, "spa", 3)), ("inbc", rows[0]["sample_id"])}
    assert any("rotation 90, actions say -90" in m.problem for m in found)


def rows_id(warehouse: Path, dataset: str, i: int) -> str:
    path = warehouse / "conversations" / f"dataset={dataset}" / "part-visual_manipulation-L1-000000.parquet"
    return pq.read_table(path, partitioning=None)["sample_id"][i].as_py()


def test_mixtures_nest_cap_and_keep_trajectory_frames_for_star(warehouse: Path) -> None:
    index = read_table(Warehouse.at(warehouse), "conversations").select(["sample_id", "dataset", "variant"])
    tables = {t["config"][0].as_py(): t for t in mixtures(warehouse_index(Warehouse.at(warehouse)), 0, "run")}
    assert set(tables) == {f"{m}+{c}" for m in ("inbc", "dinbc", "dinbc_l") for c in configurations()}
    variant = dict(zip(index["sample_id"].to_pylist(), index["variant"].to_pylist(), strict=True))

    def ids(config: str, dataset: str) -> set[str]:
        t = tables[config]
        return {s for s, d in zip(t["sample_id"].to_pylist(), t["dataset"].to_pylist(), strict=True) if d == dataset}

    n_main = len(ids("inbc+A", "inbc"))
    assert n_main == 6 and len(ids("inbc+A", "loc")) == n_main and not ids("inbc+A", "act")
    assert ids("inbc+A", "loc") == ids("inbc+D", "loc") and ids("inbc+C", "spa") <= ids("inbc+D", "spa")
    assert all(variant[s] == "*" for s in ids("inbc+A*", "loc") | ids("inbc+D*", "spa") | ids("inbc+D*", "det"))
    assert len(ids("dinbc_l+A", "dinbc_l")) == 6 + 6  # plans and reference descriptions
    half = {t["config"][0].as_py(): t for t in mixtures(table_index(index), 0, "run", ratios={"loc": 0.5})}
    assert len([d for d in half["inbc+A"]["dataset"].to_pylist() if d == "loc"]) == 3
    shuffled = index.take(list(reversed(range(index.num_rows))))
    assert [t.to_pylist() for t in mixtures(table_index(shuffled), 0, "run")] == [t.to_pylist() for t in tables.values()]
    counts = write_mixtures(Warehouse.at(warehouse), 0, "run")
    assert read_table(Warehouse.at(warehouse), "mixtures").num_rows == sum(counts.values())


def test_subsets_are_uniform_over_tasks_nested_and_seeded() -> None:
    episodes = [(f"{task}-{i:03d}", task) for task, n in (("a", 50), ("b", 50), ("c", 7)) for i in range(n)]
    assert quotas({"a": 50, "b": 50, "c": 7}, 40) == {"a": 17, "b": 16, "c": 7}
    small, large = select_episodes(episodes, 21, seed=1), select_episodes(episodes, 60, seed=1)
    assert len(small) == 21 and set(small) <= set(large) and len(large) == 60
    assert [sum(e.startswith(t) for e in small) for t in "abc"] == [7, 7, 7]
    assert [sum(e.startswith(t) for e in large) for t in "abc"] == [27, 26, 7]
    assert small == select_episodes(list(reversed(episodes)), 21, seed=1) != select_episodes(episodes, 21, seed=2)
    assert len(select_episodes(episodes, "0.8k", seed=0)) == len(episodes)


def test_parsed_plans_round_trip(tables) -> None:
    (ep,) = tables
    ((k, parsed),) = parse_steps(_generate("inbc", tables)[1]["gpt"])
    a = ep.actions[1]
    assert k == 2 and parsed.rotation_deg == a["rotation_deg"] and parsed.name == "red block"
    assert parsed.pick == (round(a["pick_xy"][0], 3), round(a["pick_xy"][1], 3))


def test_same_configuration_and_seed_give_the_same_bytes(warehouse: Path, tmp_path_factory) -> None:
    """A second warehouse, its datasets generated in the reverse order: same files, byte for byte."""
    other = tmp_path_factory.mktemp("again")
    _write_part(other, "visual_manipulation-L1-000000", [0, 1])
    _write_part(other, "visual_manipulation-L1-000001", [2])
    names = [*DATASETS, "inbc:single-step", "rt2:d"]
    parts = dict.fromkeys(["visual_manipulation-L1-000000", "visual_manipulation-L1-000001"], "")
    counts = {name: generate_unit(name, Warehouse.at(other), parts, 0, "run", None)[0] for name in reversed(names)}
    assert sum(counts.values()) == read_table(Warehouse.at(warehouse), "conversations").num_rows
    write_mixtures(Warehouse.at(warehouse), 0, "run")
    write_mixtures(Warehouse.at(other), 0, "run")
    for table in ("conversations", "mixtures"):
        mine = sorted(p.relative_to(warehouse) for p in (warehouse / table).rglob("*.parquet"))
        assert mine == sorted(p.relative_to(other) for p in (other / table).rglob("*.parquet")) and mine
        assert all((warehouse / p).read_bytes() == (other / p).read_bytes() for p in mine), table
