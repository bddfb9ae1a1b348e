"""`export lerobot` and `import lerobot`: the layout, the round trip, the mapping file and
bad input, in our own environment; and, in the separate environment of LeRobot's own
packages (`tests/lerobot_env.py`), LeRobot's `LeRobotDataset` reading the export,
`lerobot-doctor` checking it, LeRobot's writer making another robot's dataset for the
import, and LeRobot's Rerun visualiser opening the export."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from llara_data.datasets.registry import DATASETS
from llara_data.export.lerobot import ExportError, export_lerobot
from llara_data.importers.lerobot import find_lerobot_episodes, import_lerobot, iter_lerobot_episodes
from llara_data.importers.lerobot_mapping import MappingError, load_mapping
from llara_data.lerobot import layout as lr
from llara_data.stages.annotate import PartRows
from llara_data.stages.generate import generate_unit
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import connect
from llara_data.warehouse.views import publish_views
from tests.lerobot_env import LeRobotEnv, lerobot_env
from tests.lerobot_warehouse import build_warehouse

TASKS = ("visual_manipulation", "rearrange", "rotate", "follow_order")
SEEDS = range(2)
CONVERSATION = "SELECT sample_id, dataset, variant, episode_id, frame, images, human, gpt FROM conversations ORDER BY sample_id"


@pytest.fixture(scope="module")
def warehouse(tmp_path_factory: pytest.TempPathFactory) -> Warehouse:
    return build_warehouse(tmp_path_factory.mktemp("lr-wh") / "wh", TASKS, SEEDS)


@pytest.fixture(scope="module")
def exported(warehouse: Warehouse, tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("lr-out") / "ds"
    export_lerobot(warehouse, out, validation=0.25)
    return out


@pytest.fixture(scope="session")
def env() -> LeRobotEnv:
    started = time.monotonic()
    built = lerobot_env()
    print(f"\nLeRobot environment: {built.root} ({'built in %.0f s' % built.build_seconds if built.build_seconds else 'reused'}; "
          f"{time.monotonic() - started:.1f} s)")  # fmt: skip
    return built


def _solved(warehouse: Warehouse) -> list[tuple]:
    con = connect(warehouse)
    try:
        return con.execute("SELECT episode_id, n_steps FROM episodes WHERE success ORDER BY episode_id").fetchall()
    finally:
        con.close()


def _conversations(warehouse: Warehouse) -> list[tuple]:
    con = connect(warehouse)
    try:
        return con.execute(CONVERSATION).fetchall()
    finally:
        con.close()


def _reimport(source: Path, mapping: str | None, root: Path, datasets: tuple[str, ...] = DATASETS) -> Warehouse:
    """The library path of `llara-data import lerobot` (the import unit, annotate, generate)."""
    warehouse = Warehouse.at(root)
    indices, rejected = find_lerobot_episodes(str(source))
    assert not rejected
    summary = import_lerobot(str(source), mapping, indices, warehouse, "rt")
    assert not summary.rejects, summary.rejects
    rows = PartRows(warehouse, "rt", "llara")
    for path in summary.mcap_paths:
        rows.add_file(path)
    rows.write("p0")
    for dataset in datasets:
        generate_unit(dataset, warehouse, {"p0": ""}, 0, "rt", None)
    publish_views(warehouse)
    return warehouse


def test_the_export_has_lerobots_layout_one_frame_per_step_and_the_final_observation(warehouse: Warehouse, exported: Path) -> None:
    info = json.loads((exported / lr.INFO_PATH).read_text())
    solved = _solved(warehouse)
    assert info["codebase_version"] == "v3.0" and info["total_episodes"] == len(solved)
    assert info["total_frames"] == sum(n + 1 for _, n in solved)  # every step, and the observation after the last
    assert info["features"]["action"]["names"] == lr.ACTION_NAMES
    assert info["features"]["observation.images.front"]["info"]["camera"]["intrinsics"][0][0] == pytest.approx(640000 / 1.8)
    train, validation = (tuple(map(int, info["splits"][s].split(":"))) for s in ("train", "validation"))
    assert train[0] == 0 and train[1] == validation[0] and validation[1] == len(solved)
    episodes = pq.read_table(exported / "meta/episodes/chunk-000/file-000.parquet").to_pylist()
    assert sorted(e["llara/episode_id"] for e in episodes) == [e for e, _ in solved]
    assert [e["llara/split"] for e in episodes] == ["train"] * train[1] + ["validation"] * (validation[1] - train[1])
    data = pq.read_table(exported / "data/chunk-000/file-000.parquet").to_pylist()
    done = [r["next.done"] for r in data]
    assert sum(done) == len(solved) and all(data[e["dataset_to_index"] - 1]["next.done"] for e in episodes)
    assert (exported / "videos/observation.images.front/chunk-000/file-000.mp4").stat().st_size > 0
    assert "- LeRobot" in (exported / "README.md").read_text()


def test_round_trip_gives_the_same_conversations_sample_for_sample(warehouse: Warehouse, exported: Path, tmp_path: Path) -> None:
    back = _reimport(exported, None, tmp_path / "back")
    original = _conversations(warehouse)
    assert len(original) > 100 and _conversations(back) == original


def test_images_in_parquet_round_trip_too(warehouse: Warehouse, tmp_path: Path) -> None:
    out = tmp_path / "images"
    summary = export_lerobot(warehouse, out, video=False)
    assert not summary.video and not (out / "videos").exists()
    info = json.loads((out / lr.INFO_PATH).read_text())
    assert info["features"]["observation.images.front"]["dtype"] == "image" and info["video_path"] is None
    back = _reimport(out, None, tmp_path / "back", ("inbc", "loc"))
    keep = {"inbc", "loc"}
    assert _conversations(back) == [c for c in _conversations(warehouse) if c[1] in keep]


def test_export_guard_and_bad_options(warehouse: Warehouse, exported: Path, tmp_path: Path) -> None:
    with pytest.raises(ExportError, match="not empty"):
        export_lerobot(warehouse, exported)
    with pytest.raises(ExportError, match="would overwrite the warehouse"):
        export_lerobot(warehouse, Path(warehouse.root) / "out")
    with pytest.raises(ExportError, match="fraction"):
        export_lerobot(warehouse, tmp_path / "x", validation=1.5)
    assert not (tmp_path / "x").exists()


def test_a_broken_episode_is_a_reject_and_the_rest_import(exported: Path, tmp_path: Path) -> None:
    broken = tmp_path / "broken"
    shutil.copytree(exported, broken)
    side = broken / "meta/llara/chunk-000/file-000.parquet"
    table = pq.read_table(side)
    pq.write_table(table.slice(1), side)  # episode 0 loses its sidecar row
    results = list(iter_lerobot_episodes(str(broken), None, range(table.num_rows)))
    rejected = [r for r in results if not hasattr(r, "episode")]
    assert len(rejected) == 1 and "episode_000000" in rejected[0].source_path and "meta/llara" in rejected[0].reason
    assert len(results) - 1 == table.num_rows - 1
    (broken / lr.INFO_PATH).write_text("{")
    indices, rejects = find_lerobot_episodes(str(broken))
    assert indices == [] and "not readable JSON" in rejects[0].reason


def test_the_mapping_file_is_checked_field_by_field(tmp_path: Path) -> None:
    path = tmp_path / "m.toml"
    for text, message in (
        ("", "needs 'camera'"),
        ('camera = "c"', "give one of \\[points\\] or \\[end_effector\\]"),
        ('camera = "c"\ncolour = 1\n[points]\nfeature = "a"\npick = [0, 1]\nplace = [2, 3]', "unknown field 'colour'"),
        ('camera = "c"\n[points]\nfeature = "a"\npick = [0]\nplace = [2, 3]', "'pick' must be 2 indices"),
        ('camera = "c"\n[end_effector]\nfeature = "s"\nposition = [0, 1, 2]\ngripper = 3\nclosed_above = 0.5', "needs \\[camera_model\\]"),
        ('camera = "c"\nboxes = "nope.json"\n[points]\nfeature = "a"\npick = [0, 1]\nplace = [2, 3]', "boxes file .* not found"),
    ):
        path.write_text(text)
        with pytest.raises(MappingError, match=message):
            load_mapping(path)


# --- against LeRobot's own code, in its own environment --------------------------------------


def test_lerobots_dataset_reads_frames_actions_tasks_and_episode_boundaries(warehouse: Warehouse, exported: Path, env: LeRobotEnv) -> None:
    loaded = env.side("load", str(exported))
    solved = _solved(warehouse)
    assert loaded["total_episodes"] == len(solved) and loaded["action_names"] == lr.ACTION_NAMES
    data = pq.read_table(exported / "data/chunk-000/file-000.parquet").to_pylist()
    assert len(loaded["frames"]) == len(data) == loaded["total_frames"]
    con = connect(warehouse)
    prompts = dict(con.execute("SELECT episode_id, prompt FROM episodes").fetchall())
    con.close()
    for episode in loaded["episodes"]:
        frames = loaded["frames"][episode["from"] : episode["to"]]
        assert [f["frame_index"] for f in frames] == list(range(episode["to"] - episode["from"]))
        assert {f["episode_index"] for f in frames} == {episode["episode_index"]}
        assert [f["done"] for f in frames] == [False] * (len(frames) - 1) + [True]
        assert {f["task"] for f in frames} == set(episode["tasks"]) and "{" not in episode["tasks"][0]
        assert prompts[episode["episode_id"]].split(" ")[0] == episode["tasks"][0].split(" ")[0]
    for frame, row in zip(loaded["frames"], data, strict=True):
        assert frame["action"] == pytest.approx(row["action"]) and frame["action_image"] == pytest.approx(row["action.image"])
        assert frame["front_shape"] == [3, 128, 256] and frame["top_shape"] == [3, 128, 256]
        assert 0.05 < frame["front_mean"] < 0.95  # decoded pictures, not blank frames


def test_lerobot_doctor_finds_no_error(exported: Path, env: LeRobotEnv) -> None:
    done = env.run("lerobot-doctor", "check", str(exported), "--json")
    report = json.loads(done.stdout[done.stdout.index("{") :])
    checks = report.get("checks") or report.get("results") or []
    failed = [c for c in checks if str(c.get("severity", c.get("status", ""))).upper() == "FAIL"]
    assert checks and not failed, json.dumps(failed, indent=1)[:3000]


def test_another_robots_dataset_from_lerobots_writer_gives_the_projected_points(
    env: LeRobotEnv, tmp_path: Path, prefect_server: dict[str, str]
) -> None:
    written = env.side("write", str(tmp_path / "foreign"))
    camera = written["camera"]
    mapping = tmp_path / "mapping.toml"
    mapping.write_text(
        'camera = "observation.images.overhead"\ninstruction = "Put the cube on the mat."\n'
        '[end_effector]\nfeature = "observation.state"\nposition = [0, 1, 2]\ngripper = 3\nclosed_above = 0.5\n'
        f"[camera_model]\nintrinsics = {camera['intrinsics']}\nposition = {camera['position']}\n"
        f"rotation_xyzw = {camera['rotation_xyzw']}\n"
    )
    wh = tmp_path / "wh"
    command = [sys.executable, "-m", "llara_data_cli", "import", "lerobot", str(tmp_path / "foreign"), "--mapping", str(mapping),
               "--warehouse", str(wh), "--workers", "1", "--audit", "0"]  # fmt: skip
    done = subprocess.run(command, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stdout + done.stderr
    assert "left out: loc, det, act, fut, spa, temp need boxes; rt2 need workspace" in done.stdout
    assert "Traceback" not in done.stdout + done.stderr
    con = connect(Warehouse.at(wh))
    answers = con.execute("SELECT e.seed, c.gpt FROM conversations c JOIN episodes e USING (episode_id) WHERE c.dataset = 'inbc' ORDER BY 1").fetchall()
    con.close()
    assert len(answers) == len(written["expected"])
    for (_, gpt), expected in zip(answers, written["expected"], strict=True):
        pick, place = (f"({p[0]:.3f}, {p[1]:.3f})" for p in (expected["pick"], expected["place"]))
        assert f"Pick up the object at <b>{pick}</b>" in gpt and f"drop it at <b>{place}</b>" in gpt


def test_lerobots_rerun_visualiser_opens_the_export(exported: Path, env: LeRobotEnv, tmp_path: Path) -> None:
    saved = env.side("viz", str(exported), str(tmp_path / "viz"))
    assert saved["bytes"] > 10_000 and Path(saved["rrd"]).read_bytes()[:4] == b"RRF2"
