"""The audit recording: a valid .rrd with the documented entity layout, the same every run."""

from __future__ import annotations

import subprocess
import sys
import uuid
from collections import defaultdict
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pytest
from rerun.blueprint.components import ContainerKind, LoopMode, PanelState, PlayState
from rerun.chunk import RrdReader

from llara_data.annotate.boxes import boxes_from_mask
from llara_data.audit import AuditEpisode, episode_root, write_audit
from llara_data.audit.markdown import object_name, verbatim
from llara_data.audit.recording import _samples_by_dataset_and_step, pixel_centre
from llara_data.episode import (
    IMAGE_HEIGHT,
    IMAGE_WIDTH,
    Action,
    Episode,
    ObjectInfo,
    Observation,
    PromptAsset,
    View,
)

EPISODE_ID = "sim-visual_manipulation-7"
RERUN = Path(sys.executable).with_name("rerun")


def _view(rng: np.random.Generator, rects: dict[int, tuple[int, int, int, int]]) -> View:
    """Random pixels; table everywhere below row 33, each object a filled rectangle (x1, y1, x2, y2)."""
    rgb = rng.integers(0, 256, size=(IMAGE_HEIGHT, IMAGE_WIDTH, 3), dtype=np.uint8)
    segm = np.zeros((IMAGE_HEIGHT, IMAGE_WIDTH), dtype=np.uint8)
    segm[33:, :] = 1
    for object_id, (x1, y1, x2, y2) in rects.items():
        segm[y1:y2, x1:x2] = object_id
    return View(rgb=rgb, segm=segm)


def _box_rows(episode_id: str, frame: str, view: str, segm: np.ndarray, names: dict[int, str]) -> list[dict]:
    """Rows of the `boxes` table, from the annotator itself."""
    return [
        dict(episode_id=episode_id, frame=frame, view=view, name=names[b.object_id], **vars(b))
        for b in boxes_from_mask(segm, sorted(names))
    ]


def _fixture(episode_id: str = EPISODE_ID, seed: int = 0) -> AuditEpisode:
    """Two steps, two objects, one pick-and-place of the letter onto the bowl, one prompt asset."""
    rng = np.random.default_rng(seed)
    names = {5: "red letter T", 6: "wooden bowl"}
    objects = [
        ObjectInfo(5, names[5], "letter T", "red", "dragged"),
        ObjectInfo(6, names[6], "bowl", "wooden", "base"),
    ]
    before = {5: (40, 60, 64, 81), 6: (150, 50, 200, 92)}
    after = {5: (163, 60, 187, 81), 6: (150, 50, 200, 92)}
    observations = [
        Observation(views={"front": _view(rng, before), "top": _view(rng, before)}),
        Observation(views={"front": _view(rng, after), "top": _view(rng, after)}),
    ]
    asset_view = _view(rng, {5: (116, 54, 140, 75)})
    asset = PromptAsset(name="dragged_obj", kind="object", views={"front": asset_view, "top": asset_view}, object_ids=[5])
    episode = Episode(
        source="sim", task="visual_manipulation", partition="L1", seed=seed,
        prompt="Put the {dragged_obj} into the {base_obj}.", objects=objects,
        prompt_assets={"dragged_obj": asset}, observations=observations,
        actions=[Action(0, "pick_place", (0.4, -0.3, 0.0), (0, 0, 0, 1),
                        (0.4, 0.2, 0.0), (0, 0, 0.7071, 0.7071), moved_object_id=5)],
        success=True,
    )  # fmt: skip
    boxes = []
    for step, observation in enumerate(observations):
        for view_name, view in observation.views.items():
            boxes += _box_rows(episode_id, str(step), view_name, view.segm, names)
    for view_name, view in asset.views.items():
        boxes += _box_rows(episode_id, "dragged_obj", view_name, view.segm, names)
    actions = [
        dict(
            episode_id=episode_id, step=0, primitive="pick_place",
            pick_pos=[0.4, -0.3, 0.0], place_pos=[0.4, 0.2, 0.0], rotation_deg=90,
            pick_xy=[52 / 256, 69 / 128], place_xy=[175 / 256, 69 / 128], moved_object_id=5,
        )
    ]  # fmt: skip
    conversations = [
        _sample("inbc", episode_id, 0, "0",
                "<image>\nPut the <p>red letter T</p> into the <p>wooden bowl</p>. What is step 1?",
                "Step 1: Pick up the <p>red letter T</p> at <b>(0.203, 0.539)</b>, rotate <r>[90]</r> "
                "degrees, and drop it at <b>(0.693, 0.539)</b>."),
        _sample("loc", episode_id, None, "1",
                "<image>\nWhere is the <p>wooden bowl</p>?", "<b>(0.684, 0.555), {0.195, 0.328}</b>"),
        _sample("det", episode_id, None, "dragged_obj",
                "<image>\nList every object.",
                "<scene><p>red letter T</p> at <b>(0.5, 0.5), {0.094, 0.164}</b>.</scene>"),
    ]  # fmt: skip
    return AuditEpisode(episode=episode, episode_id=episode_id, boxes=boxes, actions=actions, conversations=conversations)


def _sample(dataset: str, episode_id: str, step: int | None, frame: str, human: str, gpt: str) -> dict:
    """A row of the `conversations` table."""
    return dict(
        sample_id=f"{dataset}-{episode_id}-{frame}", dataset=dataset, episode_id=episode_id,
        step=step, frame=frame, human=human, gpt=gpt,
    )  # fmt: skip


def _archetypes_by_entity(path: Path) -> dict[str, set[str]]:
    """Read the recording back: each entity path with the archetypes logged to it."""
    schema = RrdReader(path).store().schema()
    found: dict[str, set[str]] = defaultdict(set)
    for column in schema.component_columns():
        found[column.entity_path].add(str(column.archetype).rsplit(".", 1)[-1])
    return dict(found)


@pytest.fixture(scope="module")
def audit_file(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("audit") / "audit.rrd"
    return Path(write_audit([_fixture(), _fixture("sim-visual_manipulation-8", seed=1)], out))


def test_rrd_verifies(audit_file: Path) -> None:
    result = subprocess.run(
        [str(RERUN), "rrd", "verify", str(audit_file)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert result.returncode == 0, result.stderr


def test_only_the_final_file_is_left(audit_file: Path) -> None:
    assert sorted(p.name for p in audit_file.parent.iterdir()) == ["audit.rrd"]


def test_entity_layout(audit_file: Path) -> None:
    found = _archetypes_by_entity(audit_file)
    root = "/" + episode_root(EPISODE_ID)
    expected = {
        root: "AnnotationContext",
        f"{root}/front/rgb": "Image",
        f"{root}/top/rgb": "Image",
        f"{root}/front/segmentation": "SegmentationImage",
        f"{root}/top/segmentation": "SegmentationImage",
        f"{root}/front/boxes": "Boxes2D",
        f"{root}/top/boxes": "Boxes2D",
        f"{root}/front/action/points": "Points2D",
        f"{root}/front/action/arrow": "Arrows2D",
        f"{root}/rotation_deg": "Scalars",
        f"{root}/prompt": "TextDocument",
        f"{root}/prompt/dragged_obj/front/rgb": "Image",
        f"{root}/prompt/dragged_obj/front/segmentation": "SegmentationImage",
        f"{root}/prompt/dragged_obj/top/boxes": "Boxes2D",
        f"{root}/conversations/inbc": "TextDocument",
        f"{root}/conversations/loc": "TextDocument",
        f"{root}/conversations/det": "TextDocument",
    }
    for path, archetype in expected.items():
        assert archetype in found.get(path, set()), f"{path} lacks {archetype}; have {sorted(found)}"
    assert "/" + episode_root("sim-visual_manipulation-8") + "/front/rgb" in found


def _blueprints(path: Path) -> list[dict[str, dict[str, list]]]:
    """Each blueprint in the file: every entity with its components' last values."""
    reader = RrdReader(path)
    found = []
    for entry in reader.blueprints():
        components: dict[str, dict[str, list]] = defaultdict(dict)
        for chunk in reader.store(store=entry).stream():
            batch = chunk.to_record_batch()
            for name in batch.schema.names:
                if ":" in name:
                    components[chunk.entity_path][name] = batch.column(name).to_pylist()[-1]
        found.append(dict(components))
    return found


def _layout(path: Path) -> dict[str, dict[str, list]]:
    """The full layout (the blueprint with views), not the time-panel-only opening one."""
    (layout,) = [bp for bp in _blueprints(path) if any(e.startswith("/view/") for e in bp)]
    return layout


def _shown(rules: list[str], origin: str, entities: set[str]) -> set[str]:
    """The entities a view's contents select, by ViewContents' documented rules: `/**` is the
    subtree, the most specific matching rule wins (exact over subtree), then the last one."""
    parsed = []
    for i, rule in enumerate(rules):
        include = not rule.startswith("-")
        path = rule.lstrip("+- ").replace("$origin", origin)
        recursive = path.endswith("/**")
        parsed.append((path.removesuffix("/**"), recursive, include, i))
    shown = set()
    for entity in entities:
        matches = [(len(p), not r, i, inc) for p, r, inc, i in parsed if entity == p or (r and entity.startswith(p + "/"))]
        if matches and max(matches)[3]:
            shown.add(entity)
    return shown


def _tree(layout: dict[str, dict[str, list]], ref: str) -> tuple:
    """A container as (kind, name, [children]), a view as (class, name, origin, contents,
    2D bounds or None): the blueprint's tree as the viewer builds it from `ref` down."""
    components = layout.get(f"/{ref}", {})
    if ref.startswith("view/"):
        bounds = layout.get(f"/{ref}/VisualBounds2D", {}).get("VisualBounds2D:range", [None])[0]
        return (
            components["ViewBlueprint:class_identifier"][0],
            components["ViewBlueprint:display_name"][0],
            components["ViewBlueprint:space_origin"][0],
            layout[f"/{ref}/ViewContents"]["ViewContents:query"],
            bounds,
        )
    kind = ContainerKind(components["ContainerBlueprint:container_kind"][0]).name
    name = components.get("ContainerBlueprint:display_name", [None])[0]
    return kind, name, [_tree(layout, child) for child in components["ContainerBlueprint:contents"]]


def _expected_tab(episode_id: str) -> tuple:
    """blueprint.py's documented tab for a `_fixture` episode: pictures left, text right."""
    root = "/" + episode_root(episode_id)
    image = {"x_range": [0.0, 256.0], "y_range": [0.0, 128.0]}  # the whole 256 x 128 frame
    rgb, mask = ["+ $origin/**", "- $origin/segmentation"], ["$origin/segmentation"]
    # the dragged letter's box (116..139, 54..74) with a 10 px margin, 20 below for its label
    dragged = {"x_range": [106.0, 150.0], "y_range": [44.0, 95.0]}
    pictures = ("Vertical", None, [
        ("2D", "front: rgb, boxes, pick → place", f"{root}/front", rgb, image),
        ("2D", "top: rgb, boxes", f"{root}/top", rgb, image),
        ("Horizontal", None, [
            ("2D", "front segmentation", f"{root}/front", mask, image),
            ("2D", "top segmentation", f"{root}/top", mask, image),
            ("TimeSeries", "rotation (deg)", f"{root}/rotation_deg", ["$origin/**"], None),
        ]),
    ])  # fmt: skip
    conversations = [("TextDocument", name, f"{root}/conversations/{name}", ["$origin"], None) for name in ("inbc", "loc", "det")]
    text = ("Vertical", None, [
        ("Tabs", "conversations", conversations),
        ("Horizontal", None, [
            ("TextDocument", "prompt", f"{root}/prompt", ["$origin"], None),
            ("Grid", "reference images", [("2D", "{dragged_obj}", f"{root}/prompt/dragged_obj/front", rgb, dragged)]),
        ]),
    ])  # fmt: skip
    return "Horizontal", f"visual_manipulation · L1 · {episode_id}", [pictures, text]


def test_the_layout_is_one_documented_tab_per_episode(audit_file: Path) -> None:
    """The layout blueprint read back from the file: a tab per episode, in the given order,
    each the tree blueprint.py draws (which view shows which origin and contents, framed
    how), the first episode and the policy dataset's conversation open, the side panels
    and the time panel collapsed, the time panel on the step timeline."""
    reader = RrdReader(audit_file)
    assert [entry.application_id for entry in reader.recordings()] == ["llara-data"]
    assert len(reader.blueprints()) == 2  # the opening time panel, then the layout
    layout = _layout(audit_file)
    root = "container/" + str(uuid.UUID(bytes=bytes(layout["/viewport"]["ViewportBlueprint:root_container"][0])))
    episodes = ["sim-visual_manipulation-7", "sim-visual_manipulation-8"]
    assert _tree(layout, root) == ("Tabs", None, [_expected_tab(episode) for episode in episodes])

    tabs = layout[f"/{root}"]["ContainerBlueprint:contents"]
    assert layout[f"/{root}"]["ContainerBlueprint:active_tab"] == [tabs[0]]
    for tab in tabs:
        text = layout[f"/{tab}"]["ContainerBlueprint:contents"][1]
        conversations = layout[f"/{text}"]["ContainerBlueprint:contents"][0]
        first = layout[f"/{conversations}"]["ContainerBlueprint:contents"][0]
        assert layout[f"/{conversations}"]["ContainerBlueprint:active_tab"] == [first]  # inbc
    collapsed = [PanelState.Collapsed.value]
    assert layout["/blueprint_panel"]["PanelBlueprint:state"] == collapsed
    assert layout["/selection_panel"]["PanelBlueprint:state"] == collapsed
    assert layout["/time_panel"]["TimePanelBlueprint:state"] == collapsed
    assert layout["/time_panel"]["TimePanelBlueprint:fps"] == [1.0]


def test_each_view_shows_its_entities(audit_file: Path) -> None:
    """Which view shows what, resolved from the blueprint as the viewer resolves it, over the
    entities the recording holds: RGB views without masks, masks alone, one text per view,
    and nothing of another episode."""
    layout = _layout(audit_file)
    found = _archetypes_by_entity(audit_file)
    entities = {e for e, kinds in found.items() if kinds - {"Clear"}}
    views: dict[tuple[str, str], set[str]] = {}
    for entity, components in layout.items():
        if entity.startswith("/view/") and "ViewBlueprint:display_name" in components:
            origin = components["ViewBlueprint:space_origin"][0]
            rules = layout[f"{entity}/ViewContents"]["ViewContents:query"]
            episode = origin.split("/")[2]
            views[(episode, components["ViewBlueprint:display_name"][0])] = _shown(rules, origin, entities)
    root = "/" + episode_root(EPISODE_ID)
    ep = EPISODE_ID
    expected = {
        "front: rgb, boxes, pick → place": {
            f"{root}/front/{p}" for p in ("rgb", "boxes", "action/points", "action/labels", "action/arrow")
        },
        "top: rgb, boxes": {f"{root}/top/rgb", f"{root}/top/boxes"},
        "front segmentation": {f"{root}/front/segmentation"},
        "top segmentation": {f"{root}/top/segmentation"},
        "rotation (deg)": {f"{root}/rotation_deg"},
        "prompt": {f"{root}/prompt"},
        "{dragged_obj}": {f"{root}/prompt/dragged_obj/front/rgb", f"{root}/prompt/dragged_obj/front/boxes"},
        "inbc": {f"{root}/conversations/inbc"},
        "loc": {f"{root}/conversations/loc"},
        "det": {f"{root}/conversations/det"},
    }
    assert {name: shown for (episode, name), shown in views.items() if episode == ep} == expected
    assert len(views) == 2 * len(expected)  # the second episode's tab has the same views, on its own entities
    for (episode, _), shown in views.items():
        assert all(e.startswith(f"/episode/{episode}/") or e == f"/episode/{episode}" for e in shown)


def test_the_recording_opens_at_the_first_step_paused(audit_file: Path) -> None:
    """Both blueprints pause the `step` timeline with looping on (which ends the viewer's
    follow-the-latest mode, so a paused timeline starts at its first step), and the opening
    one comes before any episode data in the file, so the viewer is paused before it meets
    a step."""
    for blueprint in _blueprints(audit_file):
        panel = blueprint["/time_panel"]
        assert panel["TimePanelBlueprint:timeline"] == ["step"]
        assert panel["TimePanelBlueprint:play_state"] == [PlayState.Paused.value]
        assert panel["TimePanelBlueprint:loop_mode"] == [LoopMode.All.value]
    printed = subprocess.run(
        [str(RERUN), "rrd", "print", str(audit_file)], capture_output=True, text=True, timeout=120, check=True
    ).stdout.splitlines()
    first_panel = next(i for i, line in enumerate(printed) if "/time_panel" in line)
    first_data = next(i for i, line in enumerate(printed) if " - /episode/" in line)
    assert first_panel < first_data


def test_same_input_same_layout(audit_file: Path, tmp_path: Path) -> None:
    again = write_audit([_fixture(), _fixture("sim-visual_manipulation-8", seed=1)], tmp_path / "again.rrd")
    assert set(_archetypes_by_entity(again)) == set(_archetypes_by_entity(audit_file))


def test_failure_leaves_no_file(tmp_path: Path) -> None:
    out = tmp_path / "audit.rrd"
    with pytest.raises(ValueError, match="twice"):
        write_audit([_fixture(), _fixture()], out)
    with pytest.raises(ValueError, match="no episodes"):
        write_audit([], out)
    assert list(tmp_path.iterdir()) == []


def test_failure_keeps_the_previous_file(tmp_path: Path) -> None:
    out = Path(write_audit([_fixture()], tmp_path / "audit.rrd"))
    before = out.read_bytes()
    with pytest.raises(ValueError, match="twice"):
        write_audit([_fixture(), _fixture()], out)
    assert sorted(tmp_path.iterdir()) == [out]
    assert out.read_bytes() == before


def _logged(path: Path, entity: str, column: str) -> dict[int | None, list]:
    """The values logged to one component column of one entity, by step (None: static)."""
    values: dict[int | None, list] = {}
    for chunk in RrdReader(path).store().stream():
        if chunk.entity_path != entity:
            continue
        batch = chunk.to_record_batch()
        if column not in batch.schema.names:
            continue
        steps = batch.column("step").to_pylist() if "step" in batch.schema.names else [None] * batch.num_rows
        for step, value in zip(steps, batch.column(column).to_pylist(), strict=True):
            values[step] = value
    return values


def test_action_points_sit_at_pixel_centres(audit_file: Path) -> None:
    root = "/" + episode_root(EPISODE_ID)
    points = _logged(audit_file, f"{root}/front/action/points", "Points2D:positions")
    assert points[0] == [[52.5, 69.5], [175.5, 69.5]]
    arrows = _logged(audit_file, f"{root}/front/action/arrow", "Arrows2D:labels")
    assert arrows[0] == ["pick_place red letter T: rotate 90°"]


def test_pick_and_place_words_sit_above_the_moved_object(audit_file: Path) -> None:
    """Rerun writes a box's label under the box and a point's under the point: the words go
    above the moved object's box (the red letter T spans rows 60-80 at step 0), over their
    points, and the points themselves carry no label to collide with the boxes' labels."""
    root = "/" + episode_root(EPISODE_ID)
    anchors = _logged(audit_file, f"{root}/front/action/labels", "Points2D:positions")[0]
    assert _logged(audit_file, f"{root}/front/action/labels", "Points2D:labels")[0] == ["pick", "place"]
    assert [x for x, _ in anchors] == [52.5, 175.5]
    assert all(y <= 60 - 4 for _, y in anchors) and anchors[0][1] == anchors[1][1]
    assert _logged(audit_file, f"{root}/front/action/points", "Points2D:labels") == {}


def test_pixel_centre_of_normalised_points() -> None:
    assert pixel_centre(0.0, 0.0, 256, 128) == (0.5, 0.5)
    assert pixel_centre(255 / 256, 127 / 128, 256, 128) == (255.5, 127.5)
    assert pixel_centre(0.203, 0.539, 256, 128) == (51.5, 68.5)  # three-decimal text rounds down into its pixel


def test_conversations_are_shown_verbatim_per_step(audit_file: Path) -> None:
    root = "/" + episode_root(EPISODE_ID)
    inbc = _logged(audit_file, f"{root}/conversations/inbc", "TextDocument:text")
    assert r"\<p\>red letter T\</p\>" in inbc[0][0] and r"\<r\>\[90\]\</r\>" in inbc[0][0]
    assert "###### Human" in inbc[0][0] and "###### GPT" in inbc[0][0]
    assert "inbc · step 1 of 2 · 1 sample" in inbc[0][0]  # counted as people count: 2 observations
    assert "inbc · step 2 of 2 · no sample" in inbc[1][0]  # the last observation has no action
    det = _logged(audit_file, f"{root}/conversations/det", "TextDocument:text")
    for step in (0, 1):  # a sample on a prompt image shows at every step
        assert "on the prompt images" in det[step][0] and "\\<scene\\>" in det[step][0]
    loc = _logged(audit_file, f"{root}/conversations/loc", "TextDocument:text")
    assert "wooden bowl" in loc[1][0] and "no sample" in loc[0][0]  # loc's sample has frame "1" and no step


def test_the_prompt_panel_names_placeholders_facts_and_objects(audit_file: Path) -> None:
    """The static prompt text as logged: the prompt escaped, what each placeholder shows, the
    episode's facts, then every object by segmentation id with its role."""
    root = "/" + episode_root(EPISODE_ID)
    (text,) = _logged(audit_file, f"{root}/prompt", "TextDocument:text")[None]
    assert text.splitlines() == [
        r"### Put the {dragged\_obj} into the {base\_obj}.",
        "",
        "- `{dragged_obj}` is **red letter T** (object)",
        "",
        "`visual_manipulation` · partition L1 · seed 0 · sim · 1 action(s) · success **True** · suction",
        "",
        "**Objects** (segmentation id: name, role)",
        "",
        "- 5: red letter T (dragged)",
        "- 6: wooden bowl (base)",
    ]
    assert object_name(_fixture().episode, 9) == "object 9"  # an id the episode does not list


def test_verbatim_keeps_text_and_lines() -> None:
    assert verbatim("a <b>(0.5, 0.5)</b>") == r"a \<b\>(0.5, 0.5)\</b\>"
    assert verbatim("Step 1: x\nStep 2: y") == "Step 1: x  \nStep 2: y"
    assert verbatim("1. not a list") == r"1\. not a list"
    assert verbatim("- not a list") == r"\- not a list"
    assert verbatim("# not a heading") == r"\# not a heading"
    assert verbatim("    not code") == "&nbsp;&nbsp;&nbsp;&nbsp;not code"
    assert verbatim("R&D *x* [l](u)") == r"R\&D \*x\* \[l\](u)"


def test_datasets_in_tab_order() -> None:
    rows = [dict(sample_id=str(i), dataset=d, step=0) for i, d in enumerate(["det", "temp", "mine", "inbc", "loc", "dinbc"])]
    assert list(_samples_by_dataset_and_step(rows)) == ["inbc", "dinbc", "loc", "det", "temp", "mine"]


class _Camera(NamedTuple):
    K: tuple[float, ...]
    width: int
    height: int
    position: tuple[float, float, float]
    rotation: tuple[float, float, float, float]


def test_calibrated_cameras_and_object_poses_make_a_3d_view(tmp_path: Path) -> None:
    """Both cameras where the calibration puts them, the objects at each step's poses, and a
    3-D view of them beside the masks; what is logged without cameras stays as it was."""
    item = _fixture()
    for step, observation in enumerate(item.episode.observations):
        upright = (0.0, 0.0, 0.0, 1.0)
        observation.poses = {5: ((0.4, -0.3 + 0.5 * step, 0.02), upright), 6: ((0.4, 0.2, 0.0), upright)}
    k = (355555.6, 0.0, 128.0, 0.0, 355555.6, 64.0, 0.0, 0.0, 1.0)
    item.cameras = {
        "front": _Camera(k, IMAGE_WIDTH, IMAGE_HEIGHT, (1000.41, 0.0, 1000.0), (0.6533, 0.6533, -0.2706, -0.2706)),
        "top": _Camera(k, IMAGE_WIDTH, IMAGE_HEIGHT, (0.5, 0.0, 1000.0), (0.7071, 0.7071, 0.0, 0.0)),
    }
    path = Path(write_audit([item], tmp_path / "3d.rrd"))
    found = _archetypes_by_entity(path)
    root = "/" + episode_root(EPISODE_ID)
    assert found[f"{root}/front"] == found[f"{root}/top"] == {"Pinhole", "Transform3D"}
    assert "Points3D" in found[f"{root}/objects"] and "Boxes3D" in found[f"{root}/table"]
    layout = _layout(path)
    (scene,) = [e for e, c in layout.items() if c.get("ViewBlueprint:class_identifier") == ["3D"]]
    assert layout[scene]["ViewBlueprint:display_name"] == ["3-D: cameras and objects"]
    assert layout[scene]["ViewBlueprint:space_origin"] == [root]
    entities = {e for e, kinds in found.items() if kinds - {"Clear"}}
    shown = _shown(layout[f"{scene}/ViewContents"]["ViewContents:query"], root, entities)
    assert {f"{root}/{v}/rgb" for v in ("front", "top")} | {f"{root}/objects", f"{root}/table"} <= shown
    assert not {e for e in shown if "segmentation" in e or "/prompt" in e or "/conversations" in e}
