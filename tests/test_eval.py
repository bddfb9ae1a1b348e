"""Closed-loop evaluation: the query is the training query, answers go through text and back
to the simulator, unreadable and dropped actions behave as specified, results commit whole."""

from __future__ import annotations

import pickle
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from llara_data.annotate.rows import action_row, episode_rows
from llara_data.audit import episode_root
from llara_data.datasets import dinbc, inbc
from llara_data.datasets.inputs import group_episodes
from llara_data.datasets.samples import Context
from llara_data.episode import Action
from llara_data.policy.actions import random_action
from llara_data.policy.evaluation import EvalConfig, evaluate, run_unit, validate
from llara_data.policy.interface import OracleStep, Query
from llara_data.policy.loop import DROPPED, EXECUTED, RANDOM, UNPARSED, EpisodeResult, LoopOptions, eval_seeds, run_episode
from llara_data.policy.oracle import OraclePolicy
from llara_data.policy.plugins import PolicySpec, load_detector
from llara_data.policy.prompting import dialect
from llara_data.policy.results import SuccessTable
from llara_data.policy.text_action import action_text, through_text
from llara_data.sim.poses import IDENTITY, yaw_quaternion
from llara_data.tasks.episode_loop import simulate_episode
from llara_data.text.parse import ParseError
from llara_data.text.rt2 import encode_table
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import load_manifest
from llara_data.warehouse.sql import query

TASK = "visual_manipulation"
SEEDS = eval_seeds(0, 3)


class Recorder:
    """The oracle, keeping every query it was asked."""

    uses_oracle = True

    def __init__(self) -> None:
        self.queries: list[Query] = []

    def answer(self, query: Query) -> str:
        self.queries.append(query)
        return OraclePolicy().answer(query)


class Fixed:
    """A policy that always says the same thing."""

    def __init__(self, text: str) -> None:
        self.text = text
        self.asked = 0

    def answer(self, query: Query) -> str:
        self.asked += 1
        return self.text


@pytest.mark.parametrize("dataset, module", [("inbc", inbc), ("dinbc", dinbc)])
def test_the_query_is_the_training_query_of_the_same_state(dataset: str, module) -> None:
    seed = 5
    episode = simulate_episode(TASK, seed, "L1")
    tables = group_episodes(episode_rows(episode, "ep", "ep.mcap"))
    training = [r["human"] for r in module.generate(tables, Context(seed=0, run_id="r")) if r["variant"] == ""]
    recorder = Recorder()
    result = run_episode(recorder, dialect(dataset), TASK, "L1", seed)
    assert result.success and len(training) == len(recorder.queries) == 1
    assert [q.human for q in recorder.queries] == training
    assert recorder.queries[0].image.shape == (128, 256, 3) and recorder.queries[0].png.startswith(b"\x89PNG")


def test_history_rows_are_the_annotated_rows(episode) -> None:
    annotated = episode_rows(episode, "ep", "ep.mcap")["actions"]
    keys = ("step", "primitive", "pick_pos", "place_pos", "rotation_deg", "pick_xy", "place_xy")
    for action, row in zip(episode.actions, annotated, strict=True):
        assert {k: action_row(action)[k] for k in keys} == {k: row[k] for k in keys}


def test_oracle_answer_is_llara_text_and_reads_back_as_through_text() -> None:
    action = Action(1, "pick_place", (0.41, -0.2, 0.03), IDENTITY, (0.6, 0.21, 0.05), yaw_quaternion(np.radians(-45)))
    query = Query("q", np.zeros((128, 256, 3), np.uint8), "inbc", TASK, "L1", 0, 1, lambda: OracleStep(action, "red block"))
    answer = OraclePolicy().answer(query)
    assert answer == f"Step 2: {action_text(action, 'red block')}"
    assert "<r>[45]</r>" in answer
    assert dialect("inbc").parse(answer, 1, "suction") == through_text(action)


def test_points_outside_the_image_are_moved_to_its_edge() -> None:
    far = "Sweep the object at <b>(-3.000, 0.500)</b>, rotate <r>[0]</r> degrees, and stop at <b>(999.000, 1.200)</b>."
    action = dialect("inbc").parse(far, 0, "spatula")
    assert action_row(action)["pick_xy"] == [0.0, 0.5] and action_row(action)["place_xy"] == [1.0, 1.0]


@pytest.mark.parametrize("dataset", ["rt2", "rt2_image"])
def test_token_answers_decode_to_their_values(dataset: str) -> None:
    action = Action(0, "pick_place", (0.41, -0.2, 0.0), IDENTITY, (0.6, 0.21, 0.0), IDENTITY)
    query = Query("q", np.zeros((128, 256, 3), np.uint8), dataset, TASK, "L1", 0, 0, lambda: OracleStep(action, None))
    answer = OraclePolicy().answer(query)
    assert answer.startswith("Step 1: 31")
    back = dialect(dataset).parse(answer, 0, "spatula")
    assert back.primitive == "push"  # the task's tool decides, as in VIMA-Bench
    assert np.allclose(back.pose0_position[:2], action.pose0_position[:2], atol=0.006)
    assert np.allclose(back.pose1_position[:2], action.pose1_position[:2], atol=0.006)
    if dataset == "rt2":
        bins = encode_table(action.pose0_position, action.pose1_position, 0)[:4]
        assert encode_table(back.pose0_position, back.pose1_position, 0)[:4] == bins
    with pytest.raises(ParseError):
        dialect(dataset).parse("Step 1: 31000 31001", 0, "suction")


@pytest.mark.parametrize("dataset", ["inbc", "dinbc", "rt2", "rt2_image"])
def test_oracle_text_solves_visual_manipulation(dataset: str) -> None:
    talk = dialect(dataset)
    results = [run_episode(OraclePolicy(), talk, TASK, p, s) for p in ("L1", "L2", "L3") for s in SEEDS]
    assert all(r.success for r in results), [(r.partition, r.seed, r.trace) for r in results if not r.success]
    assert all(s.outcome == EXECUTED for r in results for s in r.trace)


def test_an_unreadable_answer_is_a_failed_step_kept_verbatim() -> None:
    garbage = "I would rather not.\n<b>(0.5)</b>"
    policy = Fixed(garbage)
    result = run_episode(policy, dialect("inbc"), TASK, "L1", SEEDS[0])
    assert not result.success and policy.asked == len(result.trace) == result.max_steps
    assert all(s.outcome == UNPARSED and s.answer == garbage and s.action is None and s.error for s in result.trace)
    assert all("You have finished" not in s.query for s in result.trace)  # nothing was done


def test_random_on_parse_failure_executes_a_random_action() -> None:
    options = LoopOptions(random_on_parse_failure=True)
    result = run_episode(Fixed("no idea"), dialect("inbc"), TASK, "L1", SEEDS[0], options)
    again = run_episode(Fixed("no idea"), dialect("inbc"), TASK, "L1", SEEDS[0], options)
    assert [s.outcome for s in result.trace][:1] == [RANDOM] and result.trace[0].action is not None
    assert result.trace[0].action == again.trace[0].action  # seeded by the episode
    assert "You have finished: Step 1: Pick up the object" in result.trace[1].query
    a = random_action(0, "push", np.random.default_rng(0))
    assert a.primitive == "push" and 0.25 <= a.pose0_position[0] <= 0.75 and -0.5 <= a.pose1_position[1] <= 0.5


def test_a_dropped_action_is_ignored_but_stays_in_the_history() -> None:
    talk, options = dialect("inbc"), LoopOptions(drop_prob=0.1)
    for seed in eval_seeds(0, 80):
        result = run_episode(OraclePolicy(), talk, TASK, "L1", seed, options)
        if result.count(DROPPED):
            break
    else:
        pytest.fail("no seed dropped an action at p=0.1")
    clean = run_episode(OraclePolicy(), talk, TASK, "L1", seed)
    assert clean.success and len(clean.trace) == 1
    first = result.trace[0]
    assert first.outcome == DROPPED and first.action is not None
    assert len(result.trace) > 1 and "You have finished: Step 1:" in result.trace[1].query
    never = run_episode(OraclePolicy(), talk, TASK, "L1", seed, LoopOptions(drop_prob=1.0))
    assert not never.success and never.count(DROPPED) == never.max_steps


def test_action_prompt_is_seeded_and_goes_before_the_instruction() -> None:
    talk = dialect("inbc")
    first = Recorder()
    run_episode(first, talk, TASK, "L1", SEEDS[0], LoopOptions(action_prompt="random"))
    second = Recorder()
    run_episode(second, talk, TASK, "L1", SEEDS[0], LoopOptions(action_prompt="random"))
    fixed = Recorder()
    run_episode(fixed, talk, TASK, "L1", SEEDS[0], LoopOptions(action_prompt="2"))
    plain = Recorder()
    run_episode(plain, talk, TASK, "L1", SEEDS[0])
    assert first.queries[0].text == second.queries[0].text != plain.queries[0].text
    task_line, rest = plain.queries[0].text.split("\n", 1)
    prompted = fixed.queries[0].text
    assert prompted.startswith(task_line + "\n") and prompted.endswith(" " + rest)


def test_success_table_averages_levels_as_the_paper() -> None:
    cells = [("a", "L1", True), ("a", "L1", False), ("b", "L1", True), ("b", "L2", True)]
    results = [EpisodeResult(t, p, 0, "e", ok, None, 3) for t, p, ok in cells]
    table = SuccessTable.of(results, ("L1", "L2", "L3"))
    assert table.partitions == ("L1", "L2")
    assert table.level_average("L1") == 75.0 and table.level_average("L2") == 100.0
    assert table.mean_of_levels() == 87.5
    assert "50.0 (1/2)" in table.text() and "| b | 100.0 (1/1) | 100.0 (1/1) |" in table.markdown()


def _logged_texts(path: Path, entity: str) -> dict[int, str]:
    values: dict[int, str] = {}
    for chunk in RrdReader(path).store().stream():
        if chunk.entity_path == entity:
            batch = chunk.to_record_batch()
            if "TextDocument:text" in batch.schema.names:
                texts = batch.column("TextDocument:text").to_pylist()
                for step, text in zip(batch.column("step").to_pylist(), texts, strict=True):
                    values[step] = text[0]
    return values


def test_evaluate_commits_both_tables_and_a_recording(tmp_path: Path) -> None:
    config = EvalConfig(tasks=(TASK,), partitions=("L1", "L2"), episodes=2, warehouse=str(tmp_path), record=1, dataset="dinbc")
    lines: list[str] = []
    report = evaluate(config, progress=lines.append)
    assert report.episodes == 4 and report.solved == 4 and len(lines) == 2
    manifest = load_manifest(Warehouse.at(tmp_path))
    assert manifest and len(manifest["eval_runs"]) == 1 and len(manifest["eval_episodes"]) == 1
    runs = query(Warehouse.at(tmp_path), "SELECT policy, dataset, described_by, n_episodes, n_success, seed FROM eval_runs")[1]
    assert runs == [("oracle-text", "dinbc", "oracle-boxes", 4, 4, 0)]
    sql = "SELECT partition, seed, success, steps, trace[1].outcome, trace[1].answer FROM eval_episodes ORDER BY ALL"
    rows = query(Warehouse.at(tmp_path), sql)[1]
    assert [r[:4] for r in rows] == [(p, s, True, 1) for p in ("L1", "L2") for s in eval_seeds(0, 2)]
    assert all(r[4] == EXECUTED and r[5].startswith("Step 1: Pick up the <p>") for r in rows)
    again = evaluate(config)  # a second run adds its own rows
    assert again.run_id != report.run_id
    assert query(Warehouse.at(tmp_path), "SELECT count(DISTINCT run_id), count(*) FROM eval_episodes")[1] == [(2, 8)]
    assert report.recording is not None and Path(report.recording).is_file()
    found = query(Warehouse.at(tmp_path), f"SELECT episode_id FROM eval_episodes WHERE run_id = '{report.run_id}'")[1]
    ids = [r[0] for r in found]
    logged = {eid: _logged_texts(report.recording, f"/{episode_root(eid)}/conversations/eval") for eid in ids}
    recorded = [eid for eid, texts in logged.items() if texts]
    assert len(recorded) == 2  # record=1 per task and partition
    text = logged[recorded[0]][0]
    assert "###### GPT" in text and "\\<p\\>" in text and "executed" in text


def test_evaluate_into_a_warehouse_at_an_fsspec_url(tmp_path: Path, monkeypatch) -> None:
    from llara_data import storage

    monkeypatch.chdir(tmp_path)
    url = f"memory://llara-eval-{tmp_path.name}/warehouse"
    report = evaluate(EvalConfig(tasks=(TASK,), partitions=("L1",), episodes=2, warehouse=url, record=1))
    assert (report.episodes, report.solved) == (2, 2)
    assert query(Warehouse.at(url), "SELECT n_episodes, n_success FROM eval_runs")[1] == [(2, 2)]
    assert report.recording.startswith(storage.location(url) + "/audit/") and storage.is_file(report.recording)
    assert list(tmp_path.iterdir()) == []  # nothing of it on the local disk


def test_a_unit_and_its_results_travel_to_worker_processes() -> None:
    config = validate(EvalConfig(tasks=(TASK,), partitions=("L1",), episodes=1, record=1))
    (result,) = run_unit(config, TASK, "L1")
    assert pickle.loads(pickle.dumps(config)) == config
    back = pickle.loads(pickle.dumps(result))
    assert back.trace == result.trace and len(back.episode.observations) == 2


def test_validate_expands_and_refuses() -> None:
    config = validate(EvalConfig(tasks=(TASK,), partitions=("all",)))
    assert config.partitions == ("L1", "L2", "L3", "L4") and config.units() == [(TASK, p) for p in ("L1", "L2", "L3")]
    assert validate(EvalConfig(dataset="dinbc")).describe == "boxes"
    for bad, message in [
        (EvalConfig(tasks=("nope",)), "unknown task"),
        (EvalConfig(tasks=(TASK,), partitions=("L4",)), "not in L4"),
        (EvalConfig(partitions=("L7",)), "unknown partition"),
        (EvalConfig(episodes=0), "--episodes"),
        (EvalConfig(drop_prob=1.5), "--drop-prob"),
        (EvalConfig(describe="boxes"), "use --dataset dinbc"),
        (EvalConfig(dataset="rt2", action_prompt="random"), "no instruction"),
        (EvalConfig(action_prompt="99"), "--action-prompt"),
        (EvalConfig(detector="os:getcwd", dataset="dinbc"), "not a detector"),
        (EvalConfig(out="x.txt"), ".rrd"),
    ]:
        with pytest.raises(ValueError, match=message):
            validate(bad)


PLUGIN = """
from llara_data.policy.interface import Detection


class Boxes:
    def detect(self, image):
        return [Detection("seen thing", 0.25, 0.5, 0.125, 0.25), Detection("other", 0.1, 0.1, 0.1, 0.1)]


class Says:
    def answer(self, query):
        return "Step 1: nothing to do"


def make():
    return Says()
"""


def test_plugins_by_module_and_attribute(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    (tmp_path / "my_plugins.py").write_text(PLUGIN)
    monkeypatch.syspath_prepend(str(tmp_path))
    assert PolicySpec("my_plugins:Says").build().answer(None) == PolicySpec("my_plugins:make").build().answer(None)
    with pytest.raises(ValueError, match="no attribute"):
        PolicySpec("my_plugins:Missing").build()
    with pytest.raises(ValueError, match="cannot import"):
        PolicySpec("not_a_module_here:x").build()
    recorder = Recorder()
    run_episode(recorder, dialect("dinbc"), TASK, "L1", SEEDS[0], detector=load_detector("my_plugins:Boxes"))
    task_line = recorder.queries[0].text.splitlines()[0]
    assert task_line.count("at <b>(0.250, 0.500), {0.125, 0.250}</b>") == 2  # each object image's first box
    assert "seen thing" not in task_line  # an object image keeps its object's name
