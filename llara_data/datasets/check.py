"""`llara-data check`: every stored answer, parsed back, must say what the tables say.

Each `conversations.gpt` is parsed with `llara_data.text.parse` (or `text.rt2`) and
compared, at the three decimals the text carries, with the `boxes` and `actions` rows it
was made from: actions for the behaviour-cloning answers and act, the boxes of the
sample's frame for loc, det and spa, and of the next frame for fut and temp. Relations
are recomputed from the boxes (`text.relations`). COCO's coco_rotation and
coco_put_on_top samples, whose images have no actions rows, are checked against the boxes
alone (`_coco_action`). Work goes shard by shard, so memory does not grow with the warehouse.
"""

from __future__ import annotations

from collections import defaultdict
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path

import pyarrow as pa

from llara_data import storage
from llara_data.datasets.bc import SINGLE_STEP, moved_name, state_at
from llara_data.datasets.dinbc_l import DEFAULT_DESCRIBER, DESCRIBE, reference_image
from llara_data.datasets.inputs import EpisodeTables, Row, load_episodes
from llara_data.datasets.registry import shard_of
from llara_data.importers.coco_actions import MAX_ANGLE, PUT_ON_TOP, ROTATION
from llara_data.text.describe import Describer
from llara_data.text.formats import num
from llara_data.text.parse import (
    Located,
    ParsedAction,
    ParseError,
    parse_action,
    parse_located,
    parse_scene,
    parse_spatial,
    parse_steps,
    parse_temporal,
)
from llara_data.text.relations import spatial, temporal
from llara_data.text.rt2 import encode_image, encode_table
from llara_data.text.rt2 import parse_steps as parse_token_steps
from llara_data.warehouse.manifest import files_as_of, split_name


@dataclass(frozen=True)
class Mismatch:
    """One sample whose answer disagrees with the tables."""

    sample_id: str
    dataset: str
    episode_id: str
    frame: str
    problem: str


def _same(a: float, b: float) -> bool:
    return num(a) == num(b)


def _action_problems(p: ParsedAction, a: Row, ep: EpisodeTables, label: str) -> list[str]:
    expected = moved_name(ep, a)
    problems = []
    if p.primitive != ("push" if a["primitive"] == "push" else "pick_place"):
        problems.append(f"{label}: primitive {p.primitive}, actions say {a['primitive']}")
    if p.name != expected:
        problems.append(f"{label}: object {p.name!r}, actions say {expected!r}")
    for what, got, want in (("pick", p.pick, a["pick_xy"]), ("place", p.place, a["place_xy"])):
        if not (_same(got[0], want[0]) and _same(got[1], want[1])):
            problems.append(f"{label}: {what} ({num(got[0])}, {num(got[1])}), actions say ({num(want[0])}, {num(want[1])})")
    if p.rotation_deg != a["rotation_deg"]:
        problems.append(f"{label}: rotation {p.rotation_deg}, actions say {a['rotation_deg']}")
    return problems


def _box_matches(p: Located, b: Row) -> bool:
    return p.name == b["name"] and all(_same(getattr(p, k), b[k]) for k in ("cx", "cy", "w", "h"))


def _scene_problems(parsed: list[Located], boxes: Sequence[Row], frame: str) -> list[str]:
    if len(parsed) != len(boxes):
        return [f"scene of frame {frame} lists {len(parsed)} objects, boxes hold {len(boxes)}"]
    return [
        f"scene of frame {frame}: object {i + 1} {p.name!r} does not match its box"
        for i, (p, b) in enumerate(zip(parsed, boxes, strict=True))
        if not _box_matches(p, b)
    ]


def _plan(row: Row, ep: EpisodeTables, describer: Describer) -> list[str]:
    if row["variant"] == DESCRIBE:
        asset = ep.prompt_assets.get(row["frame"])
        if asset is None:
            return [f"no prompt asset {row['frame']!r}"]
        expected = describer.describe(reference_image(state_at(ep, 0), row["frame"], asset))
        return [] if row["gpt"] == expected else ["description differs from the one the boxes give"]
    t = row["step"]
    steps = parse_steps(row["gpt"])
    last = t + 1 if SINGLE_STEP in row["variant"].split(",") else len(ep.actions)
    if [k for k, _ in steps] != list(range(t + 1, last + 1)):
        return [f"steps {[k for k, _ in steps]}, expected {list(range(t + 1, last + 1))}"]
    return [p for k, parsed in steps for p in _action_problems(parsed, ep.actions[k - 1], ep, f"step {k}")]


def _tokens(encode: Callable[[Row], list[int]]) -> Callable[[Row, EpisodeTables, Describer], list[str]]:
    def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
        t = row["step"]
        steps = parse_token_steps(row["gpt"])
        expected = [(k, encode(a)) for k, a in enumerate(ep.actions[t:], start=t + 1)]
        problems = [] if steps == expected else [f"tokens {steps}, actions give {expected}"]
        stored = row.get("action_tokens")
        if stored is not None and list(stored) != [i for _, ids in expected for i in ids]:
            problems.append("action_tokens column differs from the actions")
        return problems

    return check


def _loc(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    p = parse_located(row["gpt"])
    if any(_box_matches(p, b) for b in ep.boxes_in(row["frame"])):
        return []
    return [f"no box of {p.name!r} in frame {row['frame']} at ({num(p.cx)}, {num(p.cy)}), {{{num(p.w)}, {num(p.h)}}}"]


def _det(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    return _scene_problems(parse_scene(row["gpt"]), ep.boxes_in(row["frame"]), row["frame"])


def _act(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    t = row["step"]
    problems = _action_problems(parse_action(row["gpt"]), ep.actions[t], ep, "action")
    return problems + _scene_problems(parse_scene(row["human"]), ep.boxes_in(str(t + 1)), str(t + 1))


def _fut(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    return _scene_problems(parse_scene(row["gpt"]), ep.boxes_in(str(row["step"] + 1)), str(row["step"] + 1))


def _spa(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    p = parse_spatial(row["gpt"])
    boxes = ep.boxes_in(row["frame"])
    for ego in (b for b in boxes if b["name"] == p.ego):
        for ref in (b for b in boxes if b["name"] == p.ref and b is not ego):
            r = spatial(ego, ref)
            if (r.horizontal, r.vertical) == (p.horizontal, p.vertical) and all(
                _same(x, y) for x, y in ((r.dx, p.dx), (r.dy, p.dy), (r.distance, p.distance))
            ):
                return []
    return [f"no pair {p.ego!r}, {p.ref!r} in frame {row['frame']} has this relation"]


def _temp(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
    p = parse_temporal(row["gpt"])
    t = row["step"]
    now = {b["object_id"]: b for b in ep.boxes_in(str(t))}
    after = {b["object_id"]: b for b in ep.boxes_in(str(t + 1))}
    ids = [i for i in now if i in after]
    for ref in (i for i in ids if now[i]["name"] == p.ref):
        for ego in (i for i in ids if now[i]["name"] == p.ego and i != ref):
            r = temporal(now[ref], now[ego], after[ref], after[ego])
            if r.change == p.change and all(_same(x, y) for x, y in ((r.ddx, p.ddx), (r.ddy, p.ddy), (r.ddistance, p.ddistance))):
                return []
    return [f"no pair {p.ref!r}, {p.ego!r} across frames {t} and {t + 1} has this change"]


def _centred(boxes: Sequence[Row], xy: tuple[float, float], name: str | None = None) -> list[Row]:
    """The boxes (of `name`, if given) whose centre is `xy` at the text's precision."""
    return [b for b in boxes if (name is None or b["name"] == name) and _same(b["cx"], xy[0]) and _same(b["cy"], xy[1])]


def _coco_action(put_on_top: bool) -> Callable[[Row, EpisodeTables, Describer], list[str]]:
    """COCO images have boxes but no actions: the answer's one step must pick at the centre
    of a box of the object it names, and place there (a rotation, within +-MAX_ANGLE) or at
    the centre of another box (put on top, no rotation)."""

    def check(row: Row, ep: EpisodeTables, _describer: Describer) -> list[str]:
        steps = parse_steps(row["gpt"])
        if [k for k, _ in steps] != [1]:
            return [f"steps {[k for k, _ in steps]}, expected [1]"]
        p, frame = steps[0][1], row["frame"]
        boxes = ep.boxes_in(frame)
        moved = _centred(boxes, p.pick, p.name)
        problems = [] if p.primitive == "pick_place" else [f"primitive {p.primitive}, expected pick_place"]
        if not moved:
            problems.append(f"no box of {p.name!r} in frame {frame} is centred at the pick ({num(p.pick[0])}, {num(p.pick[1])})")
        if put_on_top:
            if not [b for b in _centred(boxes, p.place) if all(b is not m for m in moved)]:
                problems.append(f"no other box in frame {frame} is centred at the place ({num(p.place[0])}, {num(p.place[1])})")
            if p.rotation_deg != 0:
                problems.append(f"rotation {p.rotation_deg}, putting on top rotates 0")
        else:
            if not (_same(p.place[0], p.pick[0]) and _same(p.place[1], p.pick[1])):
                problems.append("place differs from pick: a rotation leaves the object where it is")
            if not -MAX_ANGLE <= p.rotation_deg <= MAX_ANGLE:
                problems.append(f"rotation {p.rotation_deg} is outside [-{MAX_ANGLE}, {MAX_ANGLE}]")
        return problems

    return check


CHECKS: dict[str, Callable[[Row, EpisodeTables, Describer], list[str]]] = {
    "inbc": _plan,
    "dinbc": _plan,
    "dinbc_l": _plan,
    "loc": _loc,
    "det": _det,
    "act": _act,
    "fut": _fut,
    "spa": _spa,
    "temp": _temp,
    "rt2": _tokens(lambda a: encode_table(a["pick_pos"], a["place_pos"], a["rotation_deg"])),
    "rt2_image": _tokens(lambda a: encode_image(a["pick_xy"], a["place_xy"], a["rotation_deg"])),
    ROTATION: _coco_action(put_on_top=False),
    PUT_ON_TOP: _coco_action(put_on_top=True),
}


def check_rows(
    rows: Sequence[Row], episodes: Sequence[EpisodeTables], describer: Describer = DEFAULT_DESCRIBER
) -> Iterator[Mismatch]:
    """Mismatches among `rows`, against the episodes they were made from."""
    by_id = {ep.episode["episode_id"]: ep for ep in episodes}
    for row in rows:
        ep = by_id.get(row["episode_id"])
        check = CHECKS.get(row["dataset"])
        if ep is None:
            problems = ["episode not in the warehouse"]
        elif check is None:
            problems = [f"unknown dataset {row['dataset']!r}"]
        else:
            try:
                problems = check(row, ep, describer)
            except (ParseError, IndexError, KeyError, TypeError) as exc:
                problems = [f"answer does not parse or refers to nothing: {exc}"]
        for problem in problems:
            yield Mismatch(row["sample_id"], row["dataset"], row["episode_id"], row["frame"], problem)


def check_warehouse(
    warehouse: str | Path, attempt: str | None = None, describer: Describer = DEFAULT_DESCRIBER
) -> list[Mismatch]:
    """Every mismatch between the stored conversations and the boxes and actions tables
    (the current files, or with `attempt` that run attempt's); empty when all agree.
    `describer` must be the one the run used for dinbc_l's descriptions."""
    files = files_as_of(warehouse, "conversations", attempt)
    by_shard: dict[str, list[str]] = defaultdict(list)
    for f in files:
        by_shard[shard_of(split_name(f)[0])].append(f)
    mismatches: list[Mismatch] = []
    for shard, shard_files in sorted(by_shard.items()):
        episodes = load_episodes(warehouse, shard, attempt)
        rows = pa.concat_tables([storage.read_parquet(f, partitioning=None) for f in shard_files], promote_options="default")
        mismatches.extend(check_rows(rows.to_pylist(), episodes, describer))
    return mismatches
