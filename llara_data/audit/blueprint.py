"""The default Rerun layout of an audit recording: one tab per episode, readable at first sight.

Kept apart from the logging code so that the layout can change (or be replaced by a user's
own `.rbl`) without touching what is logged; it only needs to know the entity paths.

Each episode's tab puts the pictures on the left and the text on the right, so a reviewer
reads an answer beside the image it describes:

    +--------------------------------------+----------------------------------------+
    | front: rgb, boxes, pick -> place     | conversations: a tab per dataset, the  |
    |                                      | policy dataset first; every sample of  |
    +--------------------------------------+ the step, query and answer verbatim    |
    | top: rgb, boxes                      |                                        |
    |                                      +--------------------+-------------------+
    +-------+-------+-------+------------+ prompt, objects,   | reference images  |
    | front | top   | 3-D   | rotation   | episode facts      | (framed on them)  |
    | mask  | mask  |       |            |                    |                   |
    +-------+-------+-------+------------+--------------------+-------------------+

The 3-D view (when the episode's MCAP file calibrates its cameras) shows the table, the
objects where they stand at the step, and both cameras placed from the calibration, each
image drawn where it falls on the table.

The RGB views leave the masks out, so object colours are seen as they are (a name says "red
block": the block must look red); the masks have their own views. The side panels start
collapsed and the time panel shows only its controls, to give the views the room; the
timeline opens at the first step, paused (`time_panel`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import rerun.blueprint as rrb

from llara_data.episode import VIEWS

STEP_TIMELINE = "step"


@dataclass(frozen=True)
class AssetView:
    """One view of a prompt asset and the part of it to frame, (x0, x1, y0, y1) in pixels."""

    part: str  # the asset's escaped entity path part, e.g. "dragged_obj"
    view: str  # "front" or "top"
    bounds: tuple[float, float, float, float]


@dataclass
class EpisodeLayout:
    """What one episode's tab shows: its root entity path and which optional parts exist."""

    root: str  # e.g. "episode/abc123", no leading slash
    title: str
    image_size: tuple[int, int]  # (height, width) of the front and top images
    datasets: list[str] = field(default_factory=list)  # entity path parts under conversations/, in tab order
    asset_views: list[AssetView] = field(default_factory=list)
    has_actions: bool = False
    has_cameras: bool = False  # both cameras placed in 3-D from the calibration


def _bounds(x0: float, x1: float, y0: float, y1: float) -> rrb.VisualBounds2D:
    return rrb.VisualBounds2D(x_range=[x0, x1], y_range=[y0, y1])


def _image_view(origin: str, name: str, size: tuple[int, int], contents: list[str] | str = "$origin/**") -> rrb.Spatial2DView:
    """A 2D view framed on the whole image, so nothing needs zooming at first sight."""
    height, width = size
    return rrb.Spatial2DView(origin=origin, name=name, contents=contents, visual_bounds=_bounds(0, width, 0, height))


# Everything under a camera but its mask.
_RGB_CONTENTS = ["+ $origin/**", "- $origin/segmentation"]


def _reference_views(assets: list[AssetView]) -> list[AssetView]:
    """The reference images the default layout shows: each asset's front view (the one the
    prompts are built from), or its other views where it has no front one. Every view is
    logged either way, for a user's own layout."""
    fronts = {asset.part for asset in assets if asset.view == "front"}
    return [asset for asset in assets if asset.view == "front" or asset.part not in fronts]


# The 3-D view's eye: in front of the table and above it, looking at its centre.
_EYE = rrb.EyeControls3D(position=(1.6, 0.0, 0.9), look_target=(0.5, 0.0, 0.0), eye_up=(0.0, 0.0, 1.0))


def scene_view(root: str) -> rrb.Spatial3DView:
    """The table in 3-D: the objects where they stand, and each camera's image where it
    falls on the table (masks left out, as in the RGB views)."""
    masks = [f"- $origin/{view}/segmentation" for view in VIEWS]
    contents = ["+ $origin/**", *masks, "- $origin/prompt/**", "- $origin/conversations/**"]
    return rrb.Spatial3DView(origin=root, name="3-D: cameras and objects", contents=contents, eye_controls=_EYE)


def episode_tab(layout: EpisodeLayout) -> rrb.Container:
    """Images left (front over top, masks and rotation below), text right (conversations over
    the prompt and its reference images)."""
    root = f"/{layout.root}"
    size = layout.image_size
    small: list[rrb.View] = [
        _image_view(f"{root}/front", "front segmentation", size, "$origin/segmentation"),
        _image_view(f"{root}/top", "top segmentation", size, "$origin/segmentation"),
    ]
    if layout.has_cameras:
        small.append(scene_view(root))
    if layout.has_actions:
        small.append(
            rrb.TimeSeriesView(
                origin=f"{root}/rotation_deg",
                name="rotation (deg)",
                plot_legend=rrb.PlotLegend(visible=False),
                axis_y=rrb.ScalarAxis(range=(-360.0, 360.0)),
            )
        )
    pictures = rrb.Vertical(
        _image_view(f"{root}/front", "front: rgb, boxes, pick → place", size, _RGB_CONTENTS),
        _image_view(f"{root}/top", "top: rgb, boxes", size, _RGB_CONTENTS),
        rrb.Horizontal(*small),
        row_shares=[2.0, 2.0, 1.0],
    )

    prompt: list[rrb.Container | rrb.View] = [rrb.TextDocumentView(origin=f"{root}/prompt", contents="$origin", name="prompt")]
    references = _reference_views(layout.asset_views)
    if references:
        prompt.append(
            rrb.Grid(
                *(
                    rrb.Spatial2DView(
                        origin=f"{root}/prompt/{asset.part}/{asset.view}",
                        name=f"{{{asset.part}}}" if asset.view == "front" else f"{{{asset.part}}} {asset.view}",
                        contents=_RGB_CONTENTS,
                        visual_bounds=_bounds(*asset.bounds),
                    )
                    for asset in references
                ),
                grid_columns=1 if len(references) < 3 else 2,
                name="reference images",
            )
        )
    text: list[rrb.Container | rrb.View] = []
    if layout.datasets:
        text.append(
            rrb.Tabs(
                *(
                    rrb.TextDocumentView(origin=f"{root}/conversations/{dataset}", contents="$origin", name=dataset)
                    for dataset in layout.datasets
                ),
                active_tab=0,
                name="conversations",
            )
        )
    text.append(rrb.Horizontal(*prompt, column_shares=[1.0, 1.3][: len(prompt)]))
    right = rrb.Vertical(*text, row_shares=[3.0, 2.0][: len(text)])
    return rrb.Horizontal(pictures, right, column_shares=[1.15, 1.0], name=layout.title)


def time_panel() -> rrb.TimePanel:
    """The step timeline, paused: the recording opens at its first step and stays where the
    reviewer steps to.

    The viewer's default is to follow the latest data, which for a file means the last step
    (the final observation, where no action or sample is shown), and following snaps back
    there after each step back. Paused alone keeps following in force (a paused follower
    starts at the end); a loop mode other than off ends following, so a paused timeline
    starts at its first step. Looping over the whole recording is what play then does."""
    return rrb.TimePanel(timeline=STEP_TIMELINE, state="collapsed", fps=1.0, play_state="paused", loop_mode="all")


def opening_blueprint() -> rrb.Blueprint:
    """Only the time panel, sent before any data: the viewer then meets the timeline paused,
    where the full layout, sent once every episode is logged, would come too late."""
    return rrb.Blueprint(time_panel(), collapse_panels=False)


def audit_blueprint(layouts: list[EpisodeLayout]) -> rrb.Blueprint:
    """A tab per episode, the first one open, and the time panel on the step timeline."""
    return rrb.Blueprint(
        rrb.Tabs(*(episode_tab(layout) for layout in layouts), active_tab=0),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
        time_panel(),
        collapse_panels=False,
    )
