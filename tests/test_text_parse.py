"""Parsing LLaRA text back to values, relations between boxes, and RT-2 tokens."""

from __future__ import annotations

import pytest

from llara_data.text.describe import BoxDescriber, ReferenceImage, looks
from llara_data.text.formats import action, located, num, scene, spatial, step, temporal
from llara_data.text.parse import ParseError, parse_action, parse_located, parse_scene, parse_spatial, parse_steps, parse_temporal
from llara_data.text.relations import spatial as spatial_relation
from llara_data.text.relations import temporal as temporal_relation
from llara_data.text.rt2 import FIRST_TOKEN, N_TOKENS, decode, encode_image, quantise, unquantise
from llara_data.text.rt2 import parse_steps as token_steps


def b(cx: float, cy: float, w: float = 0.1, h: float = 0.1, name: str = "x") -> dict:
    return {"cx": cx, "cy": cy, "w": w, "h": h, "name": name}


def test_numbers_never_read_minus_zero() -> None:
    assert num(-0.0) == num(-0.0004) == "0.000" and num(-0.0006) == "-0.001" and num(0.1875) == "0.188"


def test_actions_and_plans_round_trip() -> None:
    one = action("pick_place", "green paisley letter V", (0.465, 0.617), -45, (0.711, 0.617))
    two = action("push", None, (0.1, 0.2), 30, (0.3, 0.4))
    plan = step(1, one) + "\n" + step(2, two)
    (k1, a1), (k2, a2) = parse_steps(plan)
    assert (k1, a1.primitive, a1.name, a1.pick, a1.rotation_deg, a1.place) == (
        1,
        "pick_place",
        "green paisley letter V",
        (0.465, 0.617),
        -45,
        (0.711, 0.617),
    )
    assert (k2, a2.primitive, a2.name, a2.rotation_deg) == (2, "push", None, 30)
    sloppy = (
        "step 1 : pick up the <p>red block</p> at <b>( 0.5,0.25 )</b> , rotate <r>[ 0 ]</r> degrees, "
        "and drop it at <b>(0.1, 0.2)</b>"
    )
    assert parse_action(sloppy).pick == (0.5, 0.25)
    with pytest.raises(ParseError):
        parse_steps("Step 1: move the block somewhere")


def test_boxes_scenes_and_relations_round_trip() -> None:
    assert parse_located(located("red letter V", 0.254, 0.57, 0.094, 0.156) + ".").cx == 0.254
    parsed = parse_scene(scene([("a", 0.1, 0.2, 0.3, 0.4), ("a", 0.5, 0.6, 0.7, 0.8)]))
    assert [(p.name, p.cx) for p in parsed] == [("a", 0.1), ("a", 0.5)]
    s = parse_spatial(spatial("a b", "horizontally containing", "top", "c", -0.1, 0.0, 0.1))
    assert (s.ego, s.horizontal, s.vertical, s.ref, s.dx, s.dy) == ("a b", "horizontally containing", "top", "c", -0.1, 0.0)
    for change in ("far", "closer", "same"):
        t = parse_temporal(temporal("r", change, "e", 0.01, -0.02, 0.5))
        assert (t.ref, t.change, t.ego, t.ddx, t.ddy, t.ddistance) == ("r", change, "e", 0.01, -0.02, 0.5)
    with pytest.raises(ParseError):
        parse_scene("no scene here")


def test_spatial_words_follow_the_edges() -> None:
    def words(ego: dict, ref: dict) -> tuple[str, str]:
        r = spatial_relation(ego, ref)
        return r.horizontal, r.vertical

    assert words(b(0.2, 0.2), b(0.5, 0.5)) == ("left", "top")
    assert words(b(0.8, 0.8), b(0.5, 0.5)) == ("right", "bottom")
    wide, tall = b(0.45, 0.5, w=0.6), b(0.5, 0.45, h=0.6)
    assert spatial_relation(wide, b(0.5, 0.5)).horizontal == "horizontally containing"
    assert spatial_relation(tall, b(0.5, 0.5)).vertical == "vertically containing"
    assert spatial_relation(b(0.55, 0.5, w=0.6), b(0.5, 0.5)).horizontal == "horizontally containing"
    r = spatial_relation(b(0.3, 0.4), b(0.6, 0.8))
    assert (round(r.dx, 6), round(r.dy, 6), round(r.distance, 6)) == (-0.3, -0.4, 0.5)


def test_temporal_change_has_a_dead_band() -> None:
    ref, ego = b(0.5, 0.5), b(0.7, 0.5)
    assert temporal_relation(ref, ego, ref, b(0.705, 0.5)).change == "same"
    assert temporal_relation(ref, ego, ref, b(0.72, 0.5)).change == "far"
    closer = temporal_relation(ref, ego, b(0.6, 0.5), ego)
    assert closer.change == "closer" and round(closer.ddx, 6) == -0.1 and round(closer.ddistance, 6) == -0.1


def test_rt2_values_tokens_and_back() -> None:
    assert [quantise(v) for v in (0.0, 0.5, 0.998, 1.0, -0.2, 1.3)] == [0, 128, 254, 255, 0, 255]
    for value in (0.0, 0.123, 0.5, 0.77, 0.9999):
        assert abs(unquantise(quantise(value)) - value) <= 0.5 / (N_TOKENS - 1)
    tokens = encode_image((0.465, 0.617), (0.711, 0.617), 0)
    assert tokens[4] == FIRST_TOKEN + 128 and all(FIRST_TOKEN <= t < FIRST_TOKEN + N_TOKENS for t in tokens)
    pick, place, rotation = decode(tokens)
    assert abs(pick[0] - 0.465) < 1 / 510 and abs(place[1] - 0.617) < 1 / 510 and abs(rotation) <= 360 / 510
    assert token_steps("Step 1: 31213 31156 31000 31255 31128\nStep 2: 31000 31000 31000 31000 31000") == [
        (1, [31213, 31156, 31000, 31255, 31128]),
        (2, [31000] * 5),
    ]
    with pytest.raises(ValueError):
        decode([31000, 31000, 31000, 31000, 30999])


def test_the_default_describer_uses_words_only() -> None:
    assert looks("bowl", "wooden") == "a bowl with a wooden texture"
    assert looks("letter T", "dark red") == "a dark red letter T"
    assert looks("block", "yellow polka dot") == "a block, yellow with a polka dot pattern"
    objects = {1: {"shape": "block", "texture": "red"}, 2: {"shape": "bowl", "texture": "granite"}}
    image = ReferenceImage(
        "scene",
        "scene",
        [dict(b(0.8, 0.2, name="granite bowl"), object_id=2), dict(b(0.2, 0.8, name="red block"), object_id=1)],
        objects,
    )
    text = BoxDescriber().describe(image)
    assert text == (
        "Two objects, from left to right. The first is a red block, at the bottom left. "
        "The second is a bowl with a granite texture, at the top right, above and to the right of the first."
    )
    assert not any(ch.isdigit() for ch in text)
