"""The audit stage over a real warehouse (MCAP + Parquet, no Prefect): choosing episodes by
count and seed or by id, filtering datasets, where the file goes, the CLI and the viewers."""

from __future__ import annotations

import argparse
import os
import socket
import subprocess
import sys
import time
import urllib.request
from dataclasses import replace
from pathlib import Path

import pytest
from prefect_server import start
from prefect_server import stop as stop_process
from rerun.chunk import RrdReader

from llara_data.audit import episode_root
from llara_data.audit.viewer import serve_web_viewer, web_viewer_url
from llara_data.ids import episode_id
from llara_data.record import write_episode
from llara_data.stages.audit import audit_warehouse, sample_episodes
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table, write_rows
from llara_data_cli.audit import add_audit_arguments, cmd_audit
from tests.conftest import annotate_files, make_episode
from tests.test_audit import _archetypes_by_entity

RERUN = Path(sys.executable).with_name("rerun")
TASKS = ("task_a", "task_b")
PARTITIONS = ("L1", "L2")
SEEDS = (0, 1, 2)


def _build(warehouse: Path, mcap_dir: Path | None = None) -> list[str]:
    """12 episodes (2 tasks x 2 partitions x 3 seeds) annotated into `warehouse`, with one
    inbc sample per step and one loc sample per frame; returns their ids."""
    paths, ids = [], []
    for task in TASKS:
        for partition in PARTITIONS:
            for seed in SEEDS:
                eid = episode_id("sim", task, partition, seed)
                episode = replace(make_episode(seed), task=task, partition=partition)
                path = (mcap_dir / f"{eid}.mcap") if mcap_dir else Warehouse.at(warehouse).mcap_path(task, eid)
                paths.append(write_episode(episode, path))
                ids.append(eid)
    annotate_files(paths, Warehouse.at(warehouse), "p0", "run")
    conversations = []
    for eid in ids:
        for step in range(2):
            conversations.append(dict(
                sample_id=f"inbc-{eid}-{step}", dataset="inbc", episode_id=eid, step=step, frame=str(step),
                images=[f"{eid}/front/{step}.png"], human="<image>\nWhat next?", gpt=f"Step {step + 1}: <p>red block</p>",
            ))  # fmt: skip
            conversations.append(dict(
                sample_id=f"loc-{eid}-{step}", dataset="loc", episode_id=eid, step=None, frame=str(step),
                images=[f"{eid}/front/{step}.png"], human="<image>\nWhere is the <p>wooden bowl</p>?",
                gpt="<b>(0.5, 0.5), {0.1, 0.1}</b>",
            ))  # fmt: skip
    write_rows(Warehouse.at(warehouse), "conversations", conversations, "p0")
    return ids


@pytest.fixture(scope="module")
def warehouse(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, list[str]]:
    wh = tmp_path_factory.mktemp("wh")
    return wh, _build(wh)


def _roots(path: Path) -> set[str]:
    """The episode ids a recording holds."""
    paths = RrdReader(path).store().schema().entity_paths()
    return {p.split("/")[2] for p in paths if p.startswith("/episode/") and p.count("/") >= 2}


def _entities(path: Path) -> set[str]:
    return set(RrdReader(path).store().schema().entity_paths())


def test_sampling_is_deterministic_and_independent_of_row_order(warehouse) -> None:
    wh, _ = warehouse
    rows = read_table(Warehouse.at(wh), "episodes").to_pylist()
    first = [e["episode_id"] for e in sample_episodes(rows, 5, seed=3)]
    again = [e["episode_id"] for e in sample_episodes(list(reversed(rows)), 5, seed=3)]
    assert first == again and len(set(first)) == 5
    others = {tuple(e["episode_id"] for e in sample_episodes(rows, 5, seed=s)) for s in range(8)}
    assert len(others) > 1  # the seed decides


def test_sampling_spreads_over_tasks_then_partitions(warehouse) -> None:
    wh, _ = warehouse
    rows = read_table(Warehouse.at(wh), "episodes").to_pylist()
    for seed in range(5):
        two = sample_episodes(rows, 2, seed)
        assert {e["task"] for e in two} == set(TASKS)
        four = sample_episodes(rows, 4, seed)
        assert {(e["task"], e["partition"]) for e in four} == {(t, p) for t in TASKS for p in PARTITIONS}
    assert len(sample_episodes(rows, 100, 0)) == len(rows)
    assert sample_episodes(rows, 0, 0) == []


def test_audit_by_count_writes_a_verified_recording_under_the_warehouse(warehouse) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episodes=3, seed=1)
    assert Path(result.path).parent == wh / "audit" and result.path.endswith(".rrd")
    assert len(result.episode_ids) == 3 and set(result.episode_ids) <= set(ids)
    assert result.samples == {"inbc": 6, "loc": 6}
    verify = subprocess.run([str(RERUN), "rrd", "verify", str(result.path)], capture_output=True, text=True, timeout=120)
    assert verify.returncode == 0, verify.stderr
    assert _roots(result.path) == set(result.episode_ids)
    root = "/" + episode_root(result.episode_ids[0])
    entities = _entities(result.path)
    for part in (
        "front/rgb", "top/rgb", "front/segmentation", "top/segmentation", "front/boxes", "top/boxes",
        "front/action/points", "front/action/arrow", "rotation_deg", "prompt", "conversations/inbc",
        "conversations/loc", "prompt/dragged_obj/front/rgb", "prompt/dragged_obj/front/segmentation",
        "prompt/dragged_obj/front/boxes",
    ):  # fmt: skip
        assert f"{root}/{part}" in entities, part
    again = audit_warehouse(Warehouse.at(wh), episodes=3, seed=1)
    assert again.path == result.path and again.episode_ids == result.episode_ids


def test_audit_by_id_and_prefix(warehouse) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[4]])
    assert result.episode_ids == [ids[4]]
    assert result.path == str(wh / "audit" / f"episode-{ids[4]}.rrd")
    assert _roots(result.path) == {ids[4]}
    prefixed = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[5][:6], ids[5]], out=wh / "p.rrd")
    assert prefixed.episode_ids == [ids[5]]
    both = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[7]], episodes=2, out=wh / "both.rrd")
    assert both.episode_ids[0] == ids[7] and len(set(both.episode_ids)) == 3


def test_unknown_id_is_a_clear_error(warehouse, tmp_path: Path) -> None:
    wh, _ = warehouse
    with pytest.raises(ValueError) as caught:
        audit_warehouse(Warehouse.at(wh), episode_ids=["nope"], out=tmp_path / "x.rrd")
    message = str(caught.value)
    assert "unknown episode id 'nope'" in message and "12 episodes" in message
    assert 'llara-data sql "SELECT episode_id' in message and str(wh) in message
    assert "\n" not in message
    assert not (tmp_path / "x.rrd").exists()


def test_dataset_filter(warehouse, tmp_path: Path) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]], datasets=["loc"], out=tmp_path / "loc.rrd")
    assert result.samples == {"loc": 2} and result.datasets == ["loc"]
    root = "/" + episode_root(ids[0])
    entities = _entities(result.path)
    assert f"{root}/conversations/loc" in entities and f"{root}/conversations/inbc" not in entities
    with pytest.raises(ValueError, match=r"no conversations of dataset spa in warehouse .*; it has: inbc, loc"):
        audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]], datasets=["spa"], out=tmp_path / "spa.rrd")


def test_bad_requests_and_empty_warehouse(warehouse, tmp_path: Path) -> None:
    wh, _ = warehouse
    with pytest.raises(ValueError, match="0 or more"):
        audit_warehouse(Warehouse.at(wh), episodes=-1)
    with pytest.raises(ValueError, match="nothing to audit"):
        audit_warehouse(Warehouse.at(wh), episodes=0)
    with pytest.raises(ValueError, match="no episodes in warehouse .*llara-data run"):
        audit_warehouse(Warehouse.at(tmp_path / "empty"), episodes=2)


def test_flow_call_audits_only_the_runs_episodes(warehouse, tmp_path: Path) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episodes=5, seed=0, out=tmp_path / "run.rrd", candidates=ids[:3])
    assert result.path == str(tmp_path / "run.rrd") and sorted(result.episode_ids) == sorted(ids[:3])


def test_mcap_is_found_by_the_layout_when_the_warehouse_moved(tmp_path: Path) -> None:
    ids = _build(tmp_path / "wh")
    recorded = Path(read_table(Warehouse.at(tmp_path / "wh"), "episodes").column("mcap_path")[0].as_py())
    assert not recorded.is_absolute() and (tmp_path / "wh" / recorded).is_file()  # relative to the root
    (tmp_path / "wh").rename(tmp_path / "moved")
    result = audit_warehouse(Warehouse.at(tmp_path / "moved"), episode_ids=[ids[0]])
    assert result.episode_ids == [ids[0]]


def test_missing_mcap_is_a_clear_error(tmp_path: Path) -> None:
    wh = tmp_path / "wh"
    ids = _build(wh, mcap_dir=tmp_path / "mcaps")
    (tmp_path / "mcaps" / f"{ids[0]}.mcap").unlink()
    with pytest.raises(ValueError, match=f"episode {ids[0]}: its MCAP file is missing"):
        audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]])


# --- the command line -------------------------------------------------------------------


def _cli(argv: list[str]) -> int:
    parser = add_audit_arguments(argparse.ArgumentParser(prog="llara-data audit"))
    return cmd_audit(parser.parse_args(argv))


def test_cli_writes_and_prints_the_recording(warehouse, tmp_path: Path, capsys) -> None:
    wh, ids = warehouse
    out = tmp_path / "cli.rrd"
    assert _cli(["--warehouse", str(wh), "--episode", ids[2][:8], "--dataset", "inbc", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert f"Audit:     {out.resolve()}" in printed and ids[2] in printed and f"rerun {out.resolve()}" in printed
    assert _roots(out) == {ids[2]}


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["--episode", "nope"], "unknown episode id 'nope'"),
        (["--episodes", "-2"], "--episodes must be 0 or more"),
        (["--episodes", "0"], "nothing to audit"),
        (["--episodes", "1", "--out", "x.txt"], "--out must name an .rrd file"),
        (["--episodes", "1", "--dataset", "nope"], "no conversations of dataset nope"),
    ],
)
def test_cli_mistakes_are_one_line_and_exit_2(warehouse, capsys, argv: list[str], message: str) -> None:
    wh, _ = warehouse
    with pytest.raises(SystemExit) as caught:
        _cli(["--warehouse", str(wh), *argv])
    assert caught.value.code == 2
    err = capsys.readouterr().err
    assert err.startswith("llara-data: error: ") and message in err and err.count("\n") == 1


def test_the_stage_logs_the_stored_image_bytes_and_places_both_cameras(warehouse, tmp_path: Path) -> None:
    """The frames' PNG bytes as stored (no decoded pixels), and each camera from the MCAP
    file's calibration, for the 3-D view."""
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]], out=tmp_path / "stored.rrd")
    found = _archetypes_by_entity(Path(result.path))
    root = "/" + episode_root(ids[0])
    assert found[f"{root}/front/rgb"] == found[f"{root}/top/rgb"] == {"EncodedImage"}
    assert found[f"{root}/front"] == found[f"{root}/top"] == {"Pinhole", "Transform3D"} and "Boxes3D" in found[f"{root}/table"]
    logged = []
    for chunk in RrdReader(result.path).store().stream():
        if chunk.entity_path == f"{root}/front/rgb":
            logged += [bytes(blob[0]) for blob in chunk.to_record_batch().column("EncodedImage:blob").to_pylist()]
    frames = read_table(Warehouse.at(wh), "frames").to_pylist()
    stored = {f["frame"]: f["image"]["bytes"] for f in frames if f["episode_id"] == ids[0] and f["view"] == "front"}
    assert sorted(logged) == sorted(stored[str(step)] for step in range(3))


def test_cli_spawn_streams_the_recording_to_the_viewer_on_its_port(warehouse, tmp_path: Path, capsys) -> None:
    """`rr.spawn` starts a viewer unless one listens on the port already; here a headless
    `rerun --save` listens there and keeps what it receives: the file's one recording, with
    its entities and blueprints."""
    wh, ids = warehouse
    port, received = _free_port(), tmp_path / "received.rrd"
    receiver = start([RERUN, "--bind", "127.0.0.1", "--port", str(port), "--save", received], os.environ, tmp_path / "rerun.log")
    try:
        _wait_for_port(port, receiver)
        out = tmp_path / "spawn.rrd"
        assert _cli(["--warehouse", str(wh), "--episode", ids[0], "--out", str(out), "--spawn", "--grpc-port", str(port)]) == 0
        assert f"Rerun viewer on port {port}" in capsys.readouterr().out
        time.sleep(1.0)  # the receiver writes what came in
    finally:
        stop_process(receiver)
    got, sent = RrdReader(received), RrdReader(out)
    assert [r.recording_id for r in got.recordings()] == [r.recording_id for r in sent.recordings()]
    assert len(got.blueprints()) == len(sent.blueprints()) == 2
    assert set(got.stream().collect().schema().entity_paths()) == set(sent.store().schema().entity_paths())


def _wait_for_port(port: int, process: subprocess.Popen, seconds: float = 60.0) -> None:
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline and process.poll() is None:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"nothing listens on port {port}")


def test_spawn_and_serve_are_exclusive(warehouse, capsys) -> None:
    wh, _ = warehouse
    with pytest.raises(SystemExit) as caught:
        _cli(["--warehouse", str(wh), "--spawn", "--serve"])
    assert caught.value.code == 2


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_web_viewer_serves_the_recording(warehouse, tmp_path: Path) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]], out=tmp_path / "web.rrd")
    web, grpc = _free_port(), _free_port()
    stream, url = serve_web_viewer(result.path, web_port=web, grpc_port=grpc)
    try:
        assert url == web_viewer_url(web, grpc) and f"127.0.0.1%3A{grpc}%2Fproxy" in url
        with urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=10) as page:
            assert page.status == 200 and b"<html" in page.read().lower()
        socket.create_connection(("127.0.0.1", grpc), timeout=5).close()  # the recording's server
    finally:
        stream.disconnect()


@pytest.mark.parametrize("which", ["web", "grpc"])
def test_web_viewer_on_a_taken_port_is_a_clear_error(warehouse, tmp_path: Path, which: str) -> None:
    wh, ids = warehouse
    result = audit_warehouse(Warehouse.at(wh), episode_ids=[ids[0]], out=tmp_path / "web.rrd")
    with socket.socket() as taken:
        taken.bind(("127.0.0.1", 0))
        taken.listen()
        port = taken.getsockname()[1]
        ports = {"web_port": port, "grpc_port": _free_port()} if which == "web" else {"web_port": _free_port(), "grpc_port": port}
        with pytest.raises(RuntimeError, match=f"port {port}" if which == "web" else f"127.0.0.1:{port}"):
            serve_web_viewer(result.path, **ports)


def test_the_llara_data_audit_subcommand(warehouse, tmp_path: Path, capsys) -> None:
    """`llara-data audit`, through the command's own entry point, behaves as above."""
    from llara_data_cli import main

    wh, ids = warehouse
    out = tmp_path / "main.rrd"
    assert main(["audit", "--warehouse", str(wh), "--episode", ids[1], "--out", str(out)]) == 0
    assert _roots(out) == {ids[1]}
    with pytest.raises(SystemExit) as caught:
        main(["audit", "--warehouse", str(wh), "--episode", "nope"])
    assert caught.value.code == 2 and "unknown episode id 'nope'" in capsys.readouterr().err


def test_cli_says_when_it_took_every_episode_there_is(warehouse, tmp_path: Path, capsys) -> None:
    wh, ids = warehouse
    assert _cli(["--warehouse", str(wh), "--episodes", "20", "--dataset", "inbc", "--out", str(tmp_path / "all.rrd")]) == 0
    assert f"Episodes:  {len(ids)} episodes (all there are): " in capsys.readouterr().out
    assert _cli(["--warehouse", str(wh), "--episodes", "2", "--dataset", "inbc", "--out", str(tmp_path / "two.rrd")]) == 0
    printed = capsys.readouterr().out
    assert "Episodes:  2: " in printed and "all there are" not in printed
