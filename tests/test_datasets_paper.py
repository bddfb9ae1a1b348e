"""The paper's worked examples (appendix tables), rebuilt as warehouse rows: where an answer
derives from the boxes and actions, ours must reproduce the paper's text exactly."""

from __future__ import annotations

import pytest

from llara_data.datasets.inputs import EpisodeTables
from llara_data.datasets.registry import GENERATORS
from llara_data.datasets.samples import Context
from llara_data.text.rt2 import decode_table, encode_table, tokens_text

RED_V, GREEN_V, RAINBOW_V, BLOCK = 5, 6, 7, 8
NAMES = {RED_V: "red letter V", GREEN_V: "green paisley letter V", RAINBOW_V: "rainbow letter V", BLOCK: "green paisley block"}


def box(frame: str, object_id: int, name: str, x1: int, y1: int, x2: int, y2: int) -> dict:
    """A boxes row in LLaRA's convention: integer pixel centre, size without +1, of 256 x 128."""
    return {
        "episode_id": "paper",
        "frame": frame,
        "view": "front",
        "object_id": object_id,
        "name": name,
        **dict(x1=x1, y1=y1, x2=x2, y2=y2),
        "cx": ((x1 + x2) // 2) / 256,
        "cy": ((y1 + y2) // 2) / 128,
        "w": (x2 - x1) / 256,
        "h": (y2 - y1) / 128,
    }


def action(step: int, moved: int, pick_px: tuple[int, int], place_px: tuple[int, int]) -> dict:
    pick, place = (pick_px[0] / 256, pick_px[1] / 128), (place_px[0] / 256, place_px[1] / 128)
    return {
        "episode_id": "paper",
        "step": step,
        "primitive": "pick_place",
        "pick_pos": [0.0, 0.0, 0.0],
        "place_pos": [0.0, 0.0, 0.0],
        "rotation_deg": 0,
        "pick_xy": list(pick),
        "place_xy": list(place),
        "moved_object_id": moved,
    }


SHAPES = ("letter V", "letter T", "block", "bowl")


def objects(names: dict[int, str]) -> dict[int, dict]:
    """objects rows: the name is "texture shape"."""
    rows = {}
    for i, name in names.items():
        shape = next(s for s in SHAPES if name.endswith(" " + s))
        rows[i] = {"object_id": i, "name": name, "shape": shape, "texture": name.removesuffix(" " + shape)}
    return rows


@pytest.fixture
def rearrange() -> EpisodeTables:
    """tab:aux_dt_example(2): four objects; the green paisley V goes onto the rainbow V."""
    frame0 = [
        box("0", RED_V, NAMES[RED_V], 53, 63, 77, 83),  # (0.254, 0.570), {0.094, 0.156}
        box("0", GREEN_V, NAMES[GREEN_V], 116, 63, 140, 83),  # (0.500, 0.570)
        box("0", RAINBOW_V, NAMES[RAINBOW_V], 179, 63, 203, 83),  # (0.746, 0.570)
        box("0", BLOCK, NAMES[BLOCK], 159, 39, 183, 68),  # (0.668, 0.414), {0.094, 0.227}
    ]
    frame1 = [
        box("1", RED_V, NAMES[RED_V], 53, 66, 77, 86),  # (0.254, 0.594)
        box("1", GREEN_V, NAMES[GREEN_V], 178, 60, 203, 80),  # (0.742, 0.547), {0.098, 0.156}
        box("1", RAINBOW_V, NAMES[RAINBOW_V], 179, 70, 203, 86),  # (0.746, 0.609), {0.094, 0.125}
        box("1", BLOCK, NAMES[BLOCK], 159, 39, 183, 68),
    ]
    return EpisodeTables(
        episode={"episode_id": "paper", "task": "rearrange", "prompt": "Rearrange to this {scene}."},
        objects=objects(NAMES),
        actions=[action(0, GREEN_V, (119, 79), (182, 79))],  # (0.465, 0.617) -> (0.711, 0.617)
        prompt_assets={},
        boxes={"0": frame0, "1": frame1},
    )


def _rows(name: str, ep: EpisodeTables) -> list[dict]:
    return list(GENERATORS[name]([ep], Context(0, "paper")))


SCENE_1 = (
    "<scene><p>red letter V</p> at <b>(0.254, 0.594), {0.094, 0.156}</b>. "
    "<p>green paisley letter V</p> at <b>(0.742, 0.547), {0.098, 0.156}</b>. "
    "<p>rainbow letter V</p> at <b>(0.746, 0.609), {0.094, 0.125}</b>. "
    "<p>green paisley block</p> at <b>(0.668, 0.414), {0.094, 0.227}</b>.</scene>"
)
ACTION = (
    "Pick up the <p>green paisley letter V</p> at <b>(0.465, 0.617)</b>, rotate <r>[0]</r> degrees, "
    "and drop it at <b>(0.711, 0.617)</b>."
)


def test_loc_and_det_match_the_paper(rearrange) -> None:
    loc = {r["gpt"] for r in _rows("loc", rearrange) if r["frame"] == "0"}
    assert "<p>red letter V</p> at <b>(0.254, 0.570), {0.094, 0.156}</b>." in loc
    det = next(r for r in _rows("det", rearrange) if r["frame"] == "0")
    assert det["gpt"] == (
        "<scene><p>red letter V</p> at <b>(0.254, 0.570), {0.094, 0.156}</b>. "
        "<p>green paisley letter V</p> at <b>(0.500, 0.570), {0.094, 0.156}</b>. "
        "<p>rainbow letter V</p> at <b>(0.746, 0.570), {0.094, 0.156}</b>. "
        "<p>green paisley block</p> at <b>(0.668, 0.414), {0.094, 0.227}</b>.</scene>"
    )


def test_act_and_fut_match_the_paper(rearrange) -> None:
    (act,) = _rows("act", rearrange)
    assert act["gpt"] == ACTION and SCENE_1 in act["human"] and act["frame"] == "0"
    (fut,) = _rows("fut", rearrange)
    assert fut["gpt"] == SCENE_1 and ACTION[0].lower() + ACTION[1:-1] in fut["human"]


def test_spa_matches_the_paper(rearrange) -> None:
    answers = {r["gpt"] for r in _rows("spa", rearrange) if r["frame"] == "0"}
    assert len(answers) == 12
    assert (
        "<p>red letter V</p> is left and bottom from <p>green paisley letter V</p> with 2d center distance (x,y) of "
        "<d>(-0.246, 0.000)</d> and euclidean center distance of <e>0.246</e>."
    ) in answers
    assert (
        "<p>green paisley block</p> is left and top from <p>rainbow letter V</p> with 2d center distance (x,y) of "
        "<d>(-0.078, -0.156)</d> and euclidean center distance of <e>0.175</e>."
    ) in answers


def test_temp_matches_the_paper(rearrange) -> None:
    rows = _rows("temp", rearrange)
    answers = {r["gpt"] for r in rows}
    assert len(rows) == 12 and all(SCENE_1 in r["human"] for r in rows)
    assert (
        "<p>green paisley letter V</p> moves far away from <p>red letter V</p>. 2d center distance (x,y) of "
        "<p>red letter V</p> from <p>green paisley letter V</p> changes by <d>(-0.242, 0.047)</d> and Euclidean "
        "center distance between them <e>0.244</e>."
    ) in answers
    assert (
        "<p>rainbow letter V</p> moves far away from <p>green paisley block</p>. 2d center distance (x,y) of "
        "<p>green paisley block</p> from <p>rainbow letter V</p> changes by <d>(0.000, -0.039)</d> and Euclidean "
        "center distance between them <e>0.036</e>."
    ) in answers
    query = next(r["human"] for r in rows if r["gpt"].startswith("<p>green paisley letter V</p> moves far away from <p>red"))
    assert query.index("<p>red letter V</p>") < query.index("<p>green paisley letter V</p>", query.index("</scene>"))


@pytest.fixture
def put_into() -> EpisodeTables:
    """tab:bc_example: a two-step episode at its second step."""
    names = {5: "rainbow letter T", 6: "wooden bowl", 7: "rainbow letter V"}
    return EpisodeTables(
        episode={
            "episode_id": "paper",
            "task": "follow_order",
            "prompt": "First put {dragged_obj} into {base_obj} then put the object that was previously at its south "
            "into the same {base_obj}.",
        },
        objects=objects(names),
        actions=[action(0, 5, (123, 47), (186, 70)), action(1, 7, (128, 79), (191, 79))],
        prompt_assets={
            "dragged_obj": {"name": "dragged_obj", "kind": "object", "object_ids": [5]},
            "base_obj": {"name": "base_obj", "kind": "object", "object_ids": [6]},
        },
        boxes={
            "dragged_obj": [box("dragged_obj", 5, names[5], 115, 64, 141, 88)],  # (0.500, 0.594), {0.102, 0.188}
            "base_obj": [box("base_obj", 6, names[6], 92, 47, 142, 89)],  # (0.457, 0.531), {0.195, 0.328}
        },
    )


HISTORY = (
    "You have finished: Step 1: Pick up the object at <b>(0.480, 0.367)</b>, rotate <r>[0]</r> degrees, "
    "and drop it at <b>(0.727, 0.547)</b>."
)
STEP_2 = (
    "Step 2: Pick up the <p>rainbow letter V</p> at <b>(0.500, 0.617)</b>, rotate <r>[0]</r> degrees, "
    "and drop it at <b>(0.746, 0.617)</b>."
)


def test_inbc_and_dinbc_match_the_paper(put_into) -> None:
    second = _rows("inbc", put_into)[1]
    assert second["human"].startswith(
        "<image>\n<task>First put <p>rainbow letter T</p> into <p>wooden bowl</p> then put the object that was previously "
        "at its south into the same <p>wooden bowl</p>.</task>\n"
    )
    assert second["human"].endswith("\n" + HISTORY) and second["gpt"] == STEP_2
    d = _rows("dinbc", put_into)[1]
    assert d["human"].startswith(
        "<image>\n<task>First put <p>rainbow letter T</p> at <b>(0.500, 0.594), {0.102, 0.188}</b> into <p>wooden bowl</p> "
        "at <b>(0.457, 0.531), {0.195, 0.328}</b> then put the object that was previously at its south into the same "
        "<p>wooden bowl</p> at <b>(0.457, 0.531), {0.195, 0.328}</b>.</task>\n"
    )
    assert d["human"].endswith("\n" + HISTORY) and d["gpt"] == STEP_2


def test_scene_references_match_the_paper() -> None:
    """tab:bc_hard_example: inbc names a scene by its placeholder, dinbc lists its boxes."""
    names = {5: "red letter V", 6: "green paisley letter V", 7: "rainbow letter V"}
    frame = [
        box("frame_0", 5, names[5], 53, 63, 77, 83),
        box("frame_0", 6, names[6], 116, 63, 140, 83),
        box("frame_0", 7, names[7], 179, 63, 203, 83),
    ]
    assets = {f"frame_{i}": {"name": f"frame_{i}", "kind": "scene", "object_ids": [5, 6, 7]} for i in range(3)}
    ep = EpisodeTables(
        episode={
            "episode_id": "paper",
            "task": "stack_order",
            "prompt": "Stack objects in this order {frame_0} {frame_1} {frame_2}.",
        },
        objects=objects(names),
        actions=[action(0, 6, (119, 79), (182, 79))],
        prompt_assets=assets,
        boxes={"frame_0": frame},
    )
    assert "<task>Stack objects in this order frame_0 frame_1 frame_2.</task>" in _rows("inbc", ep)[0]["human"]
    assert (
        "<task>Stack objects in this order <scene><p>red letter V</p> at <b>(0.254, 0.570), {0.094, 0.156}</b>. "
        "<p>green paisley letter V</p> at <b>(0.500, 0.570), {0.094, 0.156}</b>. <p>rainbow letter V</p> at "
        "<b>(0.746, 0.570), {0.094, 0.156}</b>.</scene> <scene></scene> <scene></scene>.</task>"
    ) in _rows("dinbc", ep)[0]["human"]
    description = next(r["gpt"] for r in _rows("dinbc_l", ep) if r["variant"] == "describe" and r["frame"] == "frame_0")
    assert description.startswith("Three objects, from left to right. The first is a red letter V, on the left.")
    assert "a letter V, green with a paisley pattern" in description and "a letter V with a rainbow texture" in description


def test_rt2_tokens_match_the_design_example() -> None:
    """DESIGN.md's `Step 1: 31213 31156 31000 31255 31128`, from table-frame values that are those ids."""
    pick = (0.25 + 0.5 * 213 / 255, -0.5 + 156 / 255, 0.0)
    place = (0.25, 0.4999, 0.0)
    tokens = encode_table(pick, place, 0)
    assert tokens_text(tokens) == "31213 31156 31000 31255 31128"
    (px, py), (qx, qy), rotation = decode_table(tokens)
    assert (round(px, 6), round(py, 6)) == (round(pick[0], 6), round(pick[1], 6))
    assert rotation == -(128 / 255 * 360 - 180)  # 127.5 rounds to 128: 0.7 degrees counter-clockwise
    assert encode_table(pick, place, 270) == encode_table(pick, place, -90)
