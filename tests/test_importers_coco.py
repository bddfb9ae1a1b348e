"""COCO-box import: images of any size become one-frame episodes whose stored boxes are
the COCO boxes; bad entries become rejects; loc, det and the two action datasets follow."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from llara_data.annotate.boxes import pixel_extents
from llara_data.datasets.coco_put_on_top import NAME as PUT_ON_TOP
from llara_data.datasets.coco_put_on_top import generate as generate_put_on_top
from llara_data.datasets.coco_rotation import MAX_ANGLE
from llara_data.datasets.coco_rotation import NAME as ROTATION
from llara_data.datasets.coco_rotation import generate as generate_rotation
from llara_data.datasets.inputs import load_episodes
from llara_data.datasets.samples import Context
from llara_data.importers import Imported, Rejected, import_coco, iter_coco_episodes
from llara_data.importers.coco import PixelBox, boxes_mask
from llara_data.record import read_episode
from llara_data.stages.generate import generate_unit
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from tests.conftest import annotate_files

ATTEMPT = "t1"  # the annotate and generate stages write (and read back) files of one run attempt
CATEGORIES = [{"id": 1, "name": "duck"}, {"id": 2, "name": "cupcake"}, {"id": 3, "name": "green pepper"}]


def _image(path: Path, width: int, height: int, seed: int = 0) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    rgb = np.random.default_rng(seed).integers(0, 255, (height, width, 3), dtype=np.uint8)
    Image.fromarray(rgb).save(path)


def _coco(tmp_path: Path, images: list[dict], annotations: list[dict], categories: list[dict] = CATEGORIES) -> Path:
    path = tmp_path / "boxes.json"
    path.write_text(json.dumps({"images": images, "annotations": annotations, "categories": categories}))
    return path


def _ann(i: int, image: int, category: int, bbox: list[float]) -> dict:
    return {"id": i, "image_id": image, "category_id": category, "bbox": bbox, "area": bbox[2] * bbox[3], "iscrowd": 0}


@pytest.fixture
def coco(tmp_path: Path) -> Path:
    """A 640x320 image with three overlapping boxes, a 640x480 one with one box, one with none."""
    _image(tmp_path / "img" / "a.jpg", 640, 320)
    _image(tmp_path / "img" / "sub" / "b.png", 640, 480, seed=1)
    _image(tmp_path / "img" / "c.png", 64, 64, seed=2)
    images = [
        {"id": 11, "file_name": "a.jpg", "width": 640, "height": 320},
        {"id": 12, "file_name": "sub/b.png"},
        {"id": 13, "file_name": "c.png", "width": 64, "height": 64},
    ]
    annotations = [
        _ann(1, 11, 1, [100.4, 50.0, 60.2, 40.0]),
        _ann(2, 11, 2, [80.0, 30.0, 200.0, 150.0]),  # contains box 1
        _ann(3, 11, 3, [270.0, 30.0, 100.0, 150.0]),  # overlaps box 2's right edge
        _ann(4, 12, 2, [0.0, 0.0, 640.0, 480.0]),  # the whole image
    ]
    return _coco(tmp_path, images, annotations)


def test_images_become_one_frame_episodes_with_exact_boxes(coco: Path, tmp_path: Path) -> None:
    results = list(iter_coco_episodes(coco, tmp_path / "img"))
    assert all(isinstance(r, Imported) for r in results)
    a, b, c = (r.episode for r in results)
    assert (a.source, a.task, a.partition, a.seed, a.source_path) == (
        "coco",
        "coco",
        "train",
        11,
        str(tmp_path / "img" / "a.jpg"),
    )
    assert [(o.object_id, o.name, o.role) for o in a.objects] == [
        (5, "duck", "detected"),
        (6, "cupcake", "detected"),
        (7, "green pepper", "detected"),
    ]
    assert a.actions == [] and len(a.observations) == 1 and list(a.observations[0].views) == ["front"]
    front = a.observations[0].views["front"]
    assert front.rgb.shape == (320, 640, 3) and np.array_equal(front.rgb, np.asarray(Image.open(tmp_path / "img" / "a.jpg")))
    # x1 = floor(x), x2 = ceil(x + w) - 1: the whole pixels each box touches
    assert {k: v for k, v in pixel_extents(front.segm).items() if k >= 5} == {
        5: (100, 50, 160, 89),
        6: (80, 30, 279, 179),
        7: (270, 30, 369, 179),
    }
    assert front.segm[70, 130] == 5  # the smaller box is drawn over the larger one
    assert b.observations[0].views["front"].rgb.shape == (480, 640, 3) and c.objects == []


def test_boxes_mask_keeps_every_extent_even_for_identical_and_shared_edge_boxes() -> None:
    boxes = [
        PixelBox(5, 10, 10, 50, 40),
        PixelBox(6, 10, 10, 50, 40),  # the same box twice (two labels on one detection)
        PixelBox(7, 10, 10, 50, 40),
        PixelBox(8, 10, 10, 30, 40),  # shares three edges with them
        PixelBox(9, 0, 0, 63, 63),  # the whole image, under everything
        PixelBox(10, 20, 20, 20, 20),  # one pixel
    ]
    extents = pixel_extents(boxes_mask(64, 64, boxes))
    assert {b.object_id: (b.x1, b.y1, b.x2, b.y2) for b in boxes} == {k: v for k, v in extents.items() if k >= 5}


def test_import_and_annotate_store_the_sizes_and_boxes(coco: Path, tmp_path: Path) -> None:
    warehouse = tmp_path / "wh"
    attempt = Attempt(Warehouse.at(warehouse), ATTEMPT)
    summary = import_coco(coco, tmp_path / "img", Warehouse.at(warehouse), "run")
    assert summary.rejects == [] and len(summary.mcap_paths) == 3
    assert all("/mcap/coco/" in p for p in summary.mcap_paths)
    assert read_episode(summary.mcap_paths[0]).source == "coco"
    annotate_files(summary.mcap_paths, attempt, "p0", "run")
    frames = {(r["width"], r["height"]) for r in read_table(attempt, "frames").to_pylist()}
    assert frames == {(640, 320), (640, 480), (64, 64)}
    ids = {e["seed"]: e["episode_id"] for e in read_table(attempt, "episodes").to_pylist()}
    boxes = {(b["episode_id"], b["name"]): b for b in read_table(attempt, "boxes").to_pylist()}
    duck = boxes[(ids[11], "duck")]
    assert (duck["x1"], duck["y1"], duck["x2"], duck["y2"]) == (100, 50, 160, 89)
    # normalised by each image's own size (LLaRA's convention: integer centre, size x2 - x1)
    assert (duck["cx"], duck["cy"], duck["w"], duck["h"]) == (130 / 640, 69 / 320, 60 / 640, 39 / 320)
    assert boxes[(ids[12], "cupcake")]["h"] == 479 / 480
    assert generate_unit("loc", attempt, {"p0": ""}, 0, "run")[0] == 4
    assert generate_unit("det", attempt, {"p0": ""}, 0, "run")[0] == 2  # images with a box
    det = next(r for r in read_table(attempt, "conversations").to_pylist() if r["dataset"] == "det" and "duck" in r["gpt"])
    assert det["gpt"].startswith("<scene><p>duck</p> at <b>(0.203, 0.216), {0.094, 0.122}</b>. <p>cupcake</p>")


def test_bad_entries_are_rejected_with_reasons_and_the_rest_import(tmp_path: Path) -> None:
    for name in ("ok.jpg", "outside.jpg", "category.jpg", "small.jpg", "flat.jpg"):
        _image(tmp_path / "img" / name, 200, 100)
    (tmp_path / "img" / "broken.jpg").write_bytes(b"not an image")
    images = [
        {"id": 1, "file_name": "ok.jpg"},
        {"id": 2, "file_name": "gone.jpg"},
        {"id": 3, "file_name": "outside.jpg"},
        {"id": 4, "file_name": "category.jpg"},
        {"id": 5, "file_name": "small.jpg", "width": 400, "height": 200},
        {"id": 6, "file_name": "broken.jpg"},
        {"id": 7, "file_name": "flat.jpg"},
        {"file_name": "no-id.jpg"},
        {"id": 1, "file_name": "again.jpg"},
    ]
    annotations = [
        _ann(1, 1, 1, [10, 10, 20, 20]),
        _ann(2, 1, 2, [199.8, 10, 0.5, 20]),  # sticks out by 0.3 px: clipped, not rejected
        _ann(3, 3, 1, [150, 10, 80, 20]),
        _ann(4, 4, 99, [10, 10, 20, 20]),
        _ann(5, 5, 1, [10, 10, 20, 20]),
        _ann(6, 7, 1, [10, 10, 0, 20]),
        _ann(7, 42, 1, [10, 10, 20, 20]),
    ]
    results = list(iter_coco_episodes(_coco(tmp_path, images, annotations), tmp_path / "img"))
    imported = [r for r in results if isinstance(r, Imported)]
    assert [r.episode.seed for r in imported] == [1]
    assert [(o.name, o.object_id) for o in imported[0].episode.objects] == [("duck", 5), ("cupcake", 6)]
    rejects = {Path(r.source_path).name: r.reason for r in results if isinstance(r, Rejected)}
    assert rejects == {
        "boxes.json#images[7]": "image entry needs an integer 'id' and a string 'file_name'",
        "boxes.json#images[8]": "image id 1 appears twice",
        "boxes.json#annotations[6]": "annotation refers to unknown image id 42",
        "gone.jpg": "image file not found",
        "outside.jpg": "annotation 3: bbox [150, 10, 80, 20] lies outside the 200x100 image",
        "category.jpg": "annotation 4: unknown category id 99",
        "small.jpg": "image is 200x100 pixels but its entry says 400x200",
        "broken.jpg": rejects["broken.jpg"],
        "flat.jpg": "annotation 6: bbox [10, 10, 0, 20] has no area",
    }
    assert rejects["broken.jpg"].startswith("not a readable image")


@pytest.mark.parametrize(
    ("content", "reason"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "not a COCO annotations file"),
        ('{"images": [], "annotations": [], "categories": [{"id": 1}]}', "categories[0] needs an integer 'id'"),
    ],
)
def test_a_malformed_annotations_file_is_one_reject(tmp_path: Path, content: str, reason: str) -> None:
    path = tmp_path / "boxes.json"
    path.write_text(content)
    summary = import_coco(path, tmp_path, Warehouse.at(tmp_path / "wh"), "run")
    assert summary.mcap_paths == [] and len(summary.rejects) == 1
    assert summary.rejects[0]["source_path"] == str(path) and summary.rejects[0]["reason"].startswith(reason)
    assert (
        import_coco(tmp_path / "missing.json", tmp_path, Warehouse.at(tmp_path / "wh"), "run").rejects[0]["reason"]
        == "annotations file not found"
    )


@pytest.fixture
def tables(coco: Path, tmp_path: Path) -> list:
    """The fixture's images, imported and annotated."""
    warehouse = tmp_path / "wh"
    attempt = Attempt(Warehouse.at(warehouse), ATTEMPT)
    annotate_files(import_coco(coco, tmp_path / "img", attempt.warehouse, "run").mcap_paths, attempt, "p0", "run")
    return load_episodes(attempt, "p0")


def test_rotation_picks_and_places_at_the_box_centre_with_a_seeded_angle(tables: list) -> None:
    ctx = Context(seed=3, run_id="run")
    rows = list(generate_rotation(tables, ctx))
    assert len(rows) == 2 and {r["dataset"] for r in rows} == {ROTATION}  # the image without boxes has none
    assert rows == list(generate_rotation(tables, ctx))
    for row in rows:
        ep = next(e for e in tables if e.episode["episode_id"] == row["episode_id"])
        box = next(b for b in ep.boxes_in("0") if f"<p>{b['name']}</p> at <b>({b['cx']:.3f}, {b['cy']:.3f}), {{" in row["human"])
        angle = int(row["human"].split(" by ")[1].split(" degrees")[0])
        assert -MAX_ANGLE <= angle <= MAX_ANGLE
        centre = f"<b>({box['cx']:.3f}, {box['cy']:.3f})</b>"
        assert (
            row["gpt"]
            == f"Step 1: Pick up the <p>{box['name']}</p> at {centre}, rotate <r>[{angle}]</r> degrees, and drop it at {centre}."
        )
        assert row["human"].startswith("<image>\n<task>Rotate the <p>") and "</task>\nAnswer with actions." in row["human"]
        assert (row["frame"], row["step"], row["variant"]) == ("0", 0, "")
    angles = {r["human"] for seed in range(8) for r in generate_rotation(tables, Context(seed=seed, run_id="run"))}
    assert len(angles) > 2  # the run seed changes the choices


def test_put_on_top_moves_one_box_centre_onto_another(tables: list) -> None:
    rows = list(generate_put_on_top(tables, Context(seed=0, run_id="run")))
    assert len(rows) == 1  # only the image with two or more boxes
    (row,) = rows
    assert row["dataset"] == PUT_ON_TOP and row["human"].startswith("<image>\n<task>Move the <p>")
    moved, target = row["human"].split("<task>Move the ")[1].split("</task>")[0].split(" on top of the ")
    pick = moved.split(" at ")[1].split(", {")[0] + "</b>"
    place = target.split(" at ")[1].split(", {")[0] + "</b>"
    assert pick != place
    assert (
        row["gpt"]
        == f"Step 1: Pick up the {moved.split(' at ')[0]} at {pick}, rotate <r>[0]</r> degrees, and drop it at {place}."
    )


def test_action_datasets_ignore_episodes_from_other_sources(tables: list) -> None:
    for ep in tables:
        ep.episode["source"] = "vima"
    assert list(generate_rotation(tables, Context(seed=0, run_id="run"))) == []
    assert list(generate_put_on_top(tables, Context(seed=0, run_id="run"))) == []
