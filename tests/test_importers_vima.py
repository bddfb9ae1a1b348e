"""VIMA-Data import on synthetic episodes written in the dataset's layout: folders, task
folders and zips; bad inputs become rejects; imported episodes annotate and generate."""

from __future__ import annotations

import io
import multiprocessing
import os
import pickle
import zipfile
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from llara_data.ids import episode_id
from llara_data.importers import (
    Imported,
    Rejected,
    find_vima_episodes,
    import_vima,
    import_vima_sources,
    iter_vima_episodes,
)
from llara_data.record import read_episode
from llara_data.stages.generate import generate_unit
from llara_data.text.coordinates import table_to_front_pixel
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from tests.conftest import annotate_files
from tests.synthetic_episodes import vima_bench_stand_ins, write_synthetic_episode

ATTEMPT = "t1"  # the annotate and generate stages write (and read back) files of one run attempt
STEPS = {"rearrange": 2, "rotate": 3}  # task -> steps of its synthetic episodes


@pytest.fixture
def dataset(tmp_path: Path) -> Path:
    """Two tasks of two episodes each, with VIMA's task-level metadata.pkl."""
    root = tmp_path / "vima"
    for task, steps in STEPS.items():
        for i in range(2):
            write_synthetic_episode(root / task / f"{i:06d}", seed=10 * steps + i, n_steps=steps)
        (root / task / "metadata.pkl").write_bytes(pickle.dumps({"n_steps_min": steps, "seed_min": 0}))
    return root


def _zip(folder: Path, path: Path, prefix: str = "vima_v6", compression: int = zipfile.ZIP_DEFLATED) -> Path:
    """The folder as a zip, like the VIMA-Data download (one top folder, then tasks)."""
    with zipfile.ZipFile(path, "w", compression) as archive:
        for file in sorted(folder.rglob("*")):
            if file.is_file():
                archive.write(file, f"{prefix}/{file.relative_to(folder)}")
    return path


def _episodes(paths: list[Path]) -> list:
    results = list(iter_vima_episodes(paths))
    assert all(isinstance(r, Imported) for r in results), [r for r in results if isinstance(r, Rejected)]
    return [r.episode for r in results]


def _replace(folder: Path, name: str, data: bytes) -> None:
    (folder / name).write_bytes(data)


def _jpeg(width: int, height: int) -> bytes:
    buffer = io.BytesIO()
    Image.new("RGB", (width, height), (47, 47, 47)).save(buffer, format="JPEG")
    return buffer.getvalue()


def test_an_episode_folder_becomes_an_episode_with_vima_names_and_placeholders(dataset: Path) -> None:
    folder = dataset / "rotate" / "000001"
    (episode,) = _episodes([folder])
    assert (episode.source, episode.task, episode.partition, episode.seed) == ("vima", "rotate", "train", 31)
    assert episode.source_path == str(folder.resolve()) and episode.success and episode.end_effector == "suction"
    assert episode.prompt == "Put the {dragged_obj} into the {base_obj} as in {scene}."
    names = {o.object_id: (o.name, o.role) for o in episode.objects}
    dragged, base = 5, 8
    assert names[dragged][1] == "dragged" and names[base] == ("wooden bowl", "base")
    assert names[6][1] == names[7][1] == "unknown"
    assert names[9] == ("purple square", "prompt")  # shown only in the scene image
    assets = episode.prompt_assets
    assert {n: (a.kind, a.object_ids) for n, a in assets.items()} == {
        "dragged_obj": ("object", [dragged]),
        "base_obj": ("object", [base]),
        "scene": ("scene", [dragged, 9]),
    }
    # object images: 0 on the object and 255 elsewhere in VIMA, our ids here
    object_mask = assets["dragged_obj"].views["front"].segm
    assert set(np.unique(object_mask)) == {0, dragged} and assets["dragged_obj"].views["front"].rgb.shape == (128, 256, 3)
    assert set(np.unique(assets["scene"].views["top"].segm)) == {0, 1, dragged, 9}
    assert len(episode.observations) == 4 and len(episode.actions) == 3
    for obs in episode.observations:
        assert obs.views.keys() == {"front", "top"}
        assert obs.views["front"].rgb.shape == (128, 256, 3) and obs.views["front"].segm.dtype == np.uint8
    first = episode.actions[0]
    assert first.primitive == "pick_place" and first.moved_object_id is None
    assert first.pose0_position[2] == 0.0 and len(first.pose1_rotation) == 4  # 2-D positions padded with z = 0


def test_three_d_positions_are_kept(dataset: Path) -> None:
    folder = dataset / "rearrange" / "000000"
    action = pickle.loads((folder / "action.pkl").read_bytes())
    for key in ("pose0_position", "pose1_position"):
        action[key] = np.concatenate([action[key], np.full((2, 1), 0.04, np.float32)], axis=1)
    _replace(folder, "action.pkl", pickle.dumps(action))
    (episode,) = _episodes([folder])
    assert [round(a.pose1_position[2], 6) for a in episode.actions] == [0.04, 0.04]


def test_folders_tasks_and_zips_give_the_same_episodes_without_extracting(dataset: Path, tmp_path: Path, monkeypatch) -> None:
    archive = _zip(dataset, tmp_path / "vima.zip")
    monkeypatch.setattr(zipfile.ZipFile, "extract", lambda *a, **k: pytest.fail("extracted"))
    monkeypatch.setattr(zipfile.ZipFile, "extractall", lambda *a, **k: pytest.fail("extracted"))
    from_zip = _episodes([archive])
    from_folders = _episodes([dataset / "rearrange", dataset / "rotate" / "000000", dataset / "rotate" / "000001"])
    assert [e.task for e in from_zip] == ["rearrange", "rearrange", "rotate", "rotate"]
    assert from_zip[0].source_path == f"{archive.resolve()}/vima_v6/rearrange/000000"
    for a, b in zip(from_zip, from_folders, strict=True):
        assert (a.task, a.seed, a.prompt, len(a.actions)) == (b.task, b.seed, b.prompt, len(b.actions))
        for oa, ob in zip(a.observations, b.observations, strict=True):
            for view in ("front", "top"):
                assert np.array_equal(oa.views[view].rgb, ob.views[view].rgb)
                assert np.array_equal(oa.views[view].segm, ob.views[view].segm)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["vima", "vima.zip"]  # nothing unpacked


def test_overlapping_paths_give_each_episode_once_and_bad_paths_are_rejected(dataset: Path, tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    (tmp_path / "notes.txt").write_text("not data")
    sources, rejects = find_vima_episodes(
        [dataset, dataset / "rearrange", tmp_path / "missing", tmp_path / "empty", tmp_path / "notes.txt"]
    )
    assert len(sources) == 4
    assert [r.reason.split(" (")[0] for r in rejects] == [
        "no such file or folder",
        "no VIMA-Data episode found",
        "not a folder or a zip file",
    ]


def test_import_writes_mcap_under_the_episode_id_and_rereads(dataset: Path, tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    summary = import_vima([dataset], Warehouse.at(warehouse), "run1")
    assert summary.rejects == [] and len(summary.mcap_paths) == 4
    folder = (dataset / "rearrange" / "000000").resolve()
    expected = warehouse / "mcap" / "rearrange" / f"{episode_id('vima', 'rearrange', 'train', str(folder))}.mcap"
    assert str(expected) in summary.mcap_paths
    episode = read_episode(expected)
    assert episode.source == "vima" and episode.source_path == str(folder) and len(episode.actions) == 2
    again = import_vima([dataset], Warehouse.at(warehouse), "run2")
    assert again.mcap_paths == summary.mcap_paths  # same inputs, same ids and files


def test_bad_episodes_are_rejected_with_reasons_and_the_rest_import(dataset: Path, tmp_path: Path) -> None:
    marker = tmp_path / "pwned"

    class Attack:
        def __reduce__(self):
            return os.system, (f"touch {marker}",)

    put, stack = dataset / "rearrange", dataset / "rotate"
    _replace(put / "000000", "trajectory.pkl", pickle.dumps({"prompt": "x", "hook": Attack()}, protocol=4))
    data = (put / "000001" / "obs.pkl").read_bytes()
    _replace(put / "000001", "obs.pkl", data[: len(data) // 2])
    (stack / "000000" / "rgb_top" / "2.jpg").unlink()
    _replace(stack / "000001", "rgb_front/1.jpg", _jpeg(100, 50))
    write_synthetic_episode(stack / "000002", seed=7, n_steps=1)
    write_synthetic_episode(stack / "000003", seed=8, n_steps=1)
    (stack / "000003" / "trajectory.pkl").unlink()

    summary = import_vima([dataset], Warehouse.at(tmp_path / "wh"), "run1")
    assert not marker.exists()
    assert len(summary.mcap_paths) == 1 and "/rotate/" in summary.mcap_paths[0]
    reasons = {Path(r["source_path"]).relative_to(dataset.resolve()).as_posix(): r["reason"] for r in summary.rejects}
    assert set(reasons) == {"rearrange/000000", "rearrange/000001", "rotate/000000", "rotate/000001", "rotate/000003"}
    assert reasons["rearrange/000000"].startswith("trajectory.pkl: unsafe pickle, not loaded: refused to load posix.system")
    assert reasons["rearrange/000001"].startswith("obs.pkl: truncated or corrupt pickle")
    assert reasons["rotate/000000"] == "missing rgb_top/2.jpg"
    assert reasons["rotate/000001"] == "rgb_front/1.jpg is 100x50 pixels but its mask is 256x128"
    assert reasons["rotate/000003"] == "missing trajectory.pkl"
    assert all(r["stage"] == "import" and r["run_id"] == "run1" for r in summary.rejects)


def test_jpeg_frames_are_kept_byte_for_byte_and_a_truncated_one_is_rejected(dataset: Path, tmp_path: Path) -> None:
    rotate = dataset / "rotate"
    whole = (rotate / "000001" / "rgb_top" / "2.jpg").read_bytes()
    _replace(rotate / "000001", "rgb_top/2.jpg", whole[: len(whole) // 2])
    grey = io.BytesIO()
    Image.open(rotate / "000000" / "rgb_front" / "1.jpg").convert("L").save(grey, format="JPEG")
    _replace(rotate / "000000", "rgb_front/1.jpg", grey.getvalue())  # one greyscale frame: decode them all

    summary = import_vima([dataset], Warehouse.at(tmp_path / "wh"), "run1")
    assert [Path(r["source_path"]).relative_to(dataset.resolve()).as_posix() for r in summary.rejects] == ["rotate/000001"]
    assert summary.rejects[0]["reason"].startswith("rgb_top/2.jpg: not a readable JPEG (OSError: image file is truncated")
    formats = {}
    for path in summary.mcap_paths:
        episode = read_episode(path, keep_encoded=True)
        folder = Path(episode.source_path)
        for t, observation in enumerate(episode.observations):
            for view, frame in observation.views.items():
                formats[folder.relative_to(dataset.resolve()).as_posix()] = frame.format
                if frame.format == "jpeg":
                    assert frame.data == (folder / f"rgb_{view}" / f"{t}.jpg").read_bytes()
                else:
                    source = Image.open(folder / f"rgb_{view}" / f"{t}.jpg").convert("RGB")
                    assert np.array_equal(frame.rgb, np.asarray(source))
    assert formats == {"rearrange/000000": "jpeg", "rearrange/000001": "jpeg", "rotate/000000": "png"}


@pytest.mark.parametrize(
    ("name", "change", "reason"),
    [
        ("obs.pkl", lambda obs: obs.pop("segm"), "obs.pkl: no 'segm'"),
        ("action.pkl", lambda a: a.update({k: v[:1] for k, v in a.items()}), "action.pkl has [1] actions for 3 frames"),
        ("action.pkl", lambda a: a.update(pose0_rotation=a["pose0_rotation"][:, :3]), "action.pkl pose0_rotation: expected"),
        ("trajectory.pkl", lambda t: t.update(end_effector_type="gripper"), "trajectory.pkl: unknown end_effector_type"),
        ("trajectory.pkl", lambda t: t["obj_id_to_info"][5].pop("texture_name"), "trajectory.pkl obj_id_to_info[5]: no"),
    ],
)
def test_malformed_pickles_are_rejected_with_what_is_wrong(dataset: Path, name: str, change, reason: str) -> None:
    folder = dataset / "rearrange" / "000000"
    with vima_bench_stand_ins():  # our own files, so plain pickle may read them back
        value = pickle.loads((folder / name).read_bytes())
        change(value)
        _replace(folder, name, pickle.dumps(value, protocol=4))
    (result,) = iter_vima_episodes([folder])
    assert isinstance(result, Rejected) and result.reason.startswith(reason), result


def test_a_corrupt_zip_member_rejects_its_episode_only(dataset: Path, tmp_path: Path) -> None:
    archive = _zip(dataset, tmp_path / "vima.zip", compression=zipfile.ZIP_STORED)
    with zipfile.ZipFile(archive) as z:
        info = z.getinfo("vima_v6/rearrange/000001/obs.pkl")
    data = bytearray(archive.read_bytes())
    data[info.header_offset + 30 + len(info.filename) + len(info.extra) + info.compress_size // 2] ^= 0xFF
    archive.write_bytes(bytes(data))
    results = list(iter_vima_episodes([archive]))
    rejects = [r for r in results if isinstance(r, Rejected)]
    assert len(results) == 4 and len(rejects) == 1
    assert rejects[0].source_path.endswith("vima.zip/vima_v6/rearrange/000001")
    assert rejects[0].reason == "obs.pkl: corrupt zip member (CRC mismatch)"


def test_workers_import_from_one_zip(dataset: Path, tmp_path: Path) -> None:
    sources, _ = find_vima_episodes([_zip(dataset, tmp_path / "vima.zip")])
    # forkserver, as the pipeline's workers: forking this many-threaded test process can
    # leave a child waiting forever on a lock another thread held at the fork
    with multiprocessing.get_context("forkserver").Pool(2) as pool:
        summaries = pool.starmap(import_vima_sources, [(sources[i::2], Warehouse.at(tmp_path / "wh"), "run") for i in range(2)])
    paths = sorted(p for s in summaries for p in s.mcap_paths)
    assert len(paths) == 4 and all(not s.rejects for s in summaries)
    assert all(len(read_episode(p).actions) in STEPS.values() for p in paths)


def _moved_box(boxes: list[dict], episode: str, frame: str, object_id: int, view: str = "front") -> dict:
    return next(b for b in boxes if (b["episode_id"], b["frame"], b["view"], b["object_id"]) == (episode, frame, view, object_id))


def test_imported_episodes_annotate_and_generate_with_picks_in_the_moved_box(dataset: Path, tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    attempt = Attempt(Warehouse.at(warehouse), ATTEMPT)
    summary = import_vima([_zip(dataset, tmp_path / "vima.zip")], Warehouse.at(warehouse), "run")
    counts = annotate_files(summary.mcap_paths, attempt, "p0", "run")
    assert counts["episodes"] == 4 and counts["rejects"] == 0 and counts["actions"] == 2 * sum(STEPS.values())
    actions, boxes = (
        read_table(attempt, "actions").to_pylist(),
        read_table(attempt, "boxes").to_pylist(),
    )
    for a in actions:
        assert a["moved_object_from"] == "masks" and a["moved_object_id"] == 5 + a["step"]  # the synthetic ground truth
        box = _moved_box(boxes, a["episode_id"], str(a["step"]), a["moved_object_id"])
        col, row = round(a["pick_xy"][0] * 256), round(a["pick_xy"][1] * 128)
        assert box["x1"] <= col <= box["x2"] and box["y1"] <= row <= box["y2"]
    for dataset_name in ("inbc", "loc", "det"):
        assert generate_unit(dataset_name, attempt, {"p0": ""}, 0, "run")[0] > 0
    inbc = [r for r in read_table(attempt, "conversations").to_pylist() if r["dataset"] == "inbc"]
    assert len(inbc) == len(actions)
    assert any("<p>wooden bowl</p>" in r["human"] for r in inbc)


def test_vima_sample_imports_annotates_and_generates(tmp_path: Path, shared_data) -> None:
    """The 13 real episodes: nothing rejected; every pick in the moved object's box.

    VIMA's oracle picks a pixel of the object's top-view mask, and the front mapping ignores
    height, so a tall object's pick can project a few pixels below its front box (the large
    ring of novel_adj: 4 px). So: inside the front box for all but at most one action and
    within 5 px for every one; and within 1 px of the top-view box (the top mapping is a
    measured fit, rounding puts two picks one pixel off an edge).
    """
    warehouse = tmp_path / "wh"
    attempt = Attempt(Warehouse.at(warehouse), ATTEMPT)
    summary = import_vima([shared_data("vima-sample")], Warehouse.at(warehouse), "run")
    assert summary.rejects == [] and len(summary.mcap_paths) == 13
    counts = annotate_files(summary.mcap_paths, attempt, "p0", "run")
    assert counts["rejects"] == 0 and counts["episodes"] == 13
    actions, boxes = (
        read_table(attempt, "actions").to_pylist(),
        read_table(attempt, "boxes").to_pylist(),
    )
    misses = 0
    for a in actions:
        x, y = a["pick_pos"][:2]
        top = _moved_box(boxes, a["episode_id"], str(a["step"]), a["moved_object_id"], "top")
        row, col = int(64 + (x - 0.5) * 251), int(128 + y * 251)
        assert top["x1"] - 1 <= col <= top["x2"] + 1 and top["y1"] - 1 <= row <= top["y2"] + 1
        front = _moved_box(boxes, a["episode_id"], str(a["step"]), a["moved_object_id"])
        col, row = table_to_front_pixel(x, y)
        assert front["x1"] - 5 <= col <= front["x2"] + 5 and front["y1"] - 5 <= row <= front["y2"] + 5
        misses += not (front["x1"] <= col <= front["x2"] and front["y1"] <= row <= front["y2"])
    assert misses <= 1
    produced = {
        name: generate_unit(name, attempt, {"p0": ""}, 0, "run")[0] for name in ("inbc", "loc", "det")
    }
    assert produced["inbc"] == len(actions) and produced["loc"] > produced["det"] > 0

    # VIMA's JPEG frames reach the frames table as the files hold them, named .jpg; the
    # prompt images (arrays in trajectory.pkl) are PNG; samples name the same files
    sources = {r["episode_id"]: Path(r["source_path"]) for r in read_table(attempt, "episodes").to_pylist()}
    frames = read_table(attempt, "frames").to_pylist()
    steps = [f for f in frames if f["frame"].isdigit()]
    assert steps and all(f["image"]["path"].endswith(".jpg") for f in steps)
    assert all(f["image"]["path"].endswith(".png") for f in frames if not f["frame"].isdigit())
    for f in steps:
        assert f["image"]["bytes"] == (sources[f["episode_id"]] / f"rgb_{f['view']}" / f"{f['frame']}.jpg").read_bytes()
    named = {f["image"]["path"] for f in frames}
    samples = read_table(attempt, "conversations").to_pylist()
    assert samples and all(ref in named for sample in samples for ref in sample["images"])


def test_missing_real_data_skips_here_and_fails_under_ci(monkeypatch: pytest.MonkeyPatch, tmp_path: Path) -> None:
    import conftest

    assert conftest.SHARED == Path(__file__).resolve().parents[1].parent / "shared"  # beside the clone, not absolute
    monkeypatch.setattr(conftest, "SHARED", tmp_path / "shared")
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception):
        conftest.shared_path("vima-sample")
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception, match="CI must run"):
        conftest.shared_path("vima-sample")
    (tmp_path / "shared" / "vima-sample").mkdir(parents=True)
    assert conftest.shared_path("vima-sample") == tmp_path / "shared" / "vima-sample"
