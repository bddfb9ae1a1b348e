"""The annotate stage over real MCAP files: bad files become rejects, the rest go on."""

from __future__ import annotations

from pathlib import Path

import numpy as np
from foxglove_schemas_protobuf.RawImage_pb2 import RawImage

from llara_data.record import write_episode
from llara_data.stages.annotate import TABLES
from llara_data.stages.collect import AnnotateAs, collect_shard
from llara_data.stages.units import annotate_code, annotate_key
from llara_data.stages.waves import Shard
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from tests.conftest import annotate_files, make_episode
from tests.test_record import rewrite


def _shrink_top_mask(topic: str, log_time: int, data: bytes) -> bytes:
    if topic != "/camera/top/segmentation" or log_time == 0:
        return data
    mask = RawImage.FromString(data)
    mask.width, mask.height, mask.step, mask.data = 128, 64, 128, np.ones((64, 128), np.uint8).tobytes()
    return mask.SerializeToString()


def test_bad_files_are_rejected_with_reasons_and_good_ones_annotated(tmp_path: Path) -> None:
    good = Path(write_episode(make_episode(0), tmp_path / "good.mcap"))
    source = Path(write_episode(make_episode(1), tmp_path / "source.mcap"))
    truncated = tmp_path / "truncated.mcap"
    truncated.write_bytes(source.read_bytes()[: source.stat().st_size // 2])
    garbage = tmp_path / "garbage.mcap"
    garbage.write_bytes(b"definitely not mcap" * 100)
    no_episode = rewrite(source, tmp_path / "no_episode.mcap", lambda t, _, d: None if t == "/episode" else d)
    mismatch = rewrite(source, tmp_path / "mismatch.mcap", _shrink_top_mask)
    missing = tmp_path / "missing.mcap"
    paths = [str(p) for p in (good, truncated, garbage, no_episode, mismatch, missing)]

    counts = annotate_files(paths, Warehouse.at(tmp_path / "wh"), "p0", "run")

    assert counts["episodes"] == 1 and counts["rejects"] == 5
    rejects = {Path(r["source_path"]).name: r for r in read_table(Warehouse.at(tmp_path / "wh"), "rejects").to_pylist()}
    assert set(rejects) == {"truncated.mcap", "garbage.mcap", "no_episode.mcap", "mismatch.mcap", "missing.mcap"}
    assert "truncated" in rejects["truncated.mcap"]["reason"]
    assert "not an MCAP file" in rejects["garbage.mcap"]["reason"]
    assert "missing required topic /episode" in rejects["no_episode.mcap"]["reason"]
    assert "segmentation size mismatch" in rejects["mismatch.mcap"]["reason"]
    assert "not found" in rejects["missing.mcap"]["reason"]
    assert all(r["stage"] == "annotate" and r["run_id"] == "run" for r in rejects.values())
    assert read_table(Warehouse.at(tmp_path / "wh"), "episodes").column("mcap_path").to_pylist() == [str(good)]


def test_hidden_objects_are_recorded_per_frame(tmp_path: Path) -> None:
    episode = make_episode(0)
    for view in episode.observations[1].views.values():
        view.segm[view.segm == 7] = 1  # the second red block is hidden at step 1
    annotate_files([str(write_episode(episode, tmp_path / "e.mcap"))], Warehouse.at(tmp_path / "wh"), "p0", "run")
    frames = {(r["frame"], r["view"]): r for r in read_table(Warehouse.at(tmp_path / "wh"), "frames").to_pylist()}
    assert frames[("1", "front")]["hidden_object_ids"] == [7]
    assert frames[("0", "front")]["hidden_object_ids"] == []
    assert frames[("dragged_obj", "front")]["hidden_object_ids"] == []
    boxes = read_table(Warehouse.at(tmp_path / "wh"), "boxes").to_pylist()
    assert not [b for b in boxes if b["frame"] == "1" and b["object_id"] == 7]


def test_a_shard_annotated_while_collected_has_the_rows_of_one_annotated_from_its_files(tmp_path: Path) -> None:
    """The collect stage's early annotation, from the episodes in memory (and from the file
    for a seed an earlier run recorded), against the annotate stage reading every file back."""
    early, late = tmp_path / "early", tmp_path / "late"
    into_early, into_late = Attempt(Warehouse.at(early), "a1"), Attempt(Warehouse.at(late), "a1")
    collect_shard(Shard("rotate", "L1", 0, (1,)), Warehouse.at(early))  # recorded before: read back, not simulated
    for task in ("visual_manipulation", "rotate", "sweep_without_exceeding"):
        shard = Shard(task, "L1", 0, (0, 1))
        collected = collect_shard(shard, into_early, AnnotateAs("run", "llara"))
        assert [a.simulated for a in collected.attempts] == [True, task != "rotate"]
        counts, work = collected.annotated
        paths = [a.path for a in collected.attempts]
        assert work.units[f"annotate/{shard.key}"]["key"] == annotate_key(paths, "llara", annotate_code())
        copies = [late / Path(p).relative_to(early) for p in paths]
        for path, copy in zip(paths, copies, strict=True):
            copy.parent.mkdir(parents=True, exist_ok=True)
            copy.write_bytes(Path(path).read_bytes())
        assert annotate_files([str(c) for c in copies], into_late, shard.key, "run") == counts
    for table in (*TABLES, "rejects"):
        assert read_table(into_early, table).equals(read_table(into_late, table)), table


def test_nothing_simulated_means_no_early_annotation(tmp_path: Path) -> None:
    shard = Shard("rotate", "L1", 0, (0,))
    attempt = Attempt(Warehouse.at(tmp_path), "a1")
    assert collect_shard(shard, Warehouse.at(tmp_path)).annotated is None  # not asked for
    assert collect_shard(shard, attempt, AnnotateAs("run", "llara")).annotated is None  # all recorded before
    assert read_table(attempt, "episodes").num_rows == 0
