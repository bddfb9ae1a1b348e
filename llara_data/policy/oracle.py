"""The oracle's side of an evaluation: boxes of the reference images from their masks (the
"oracle detector" of the paper's D-inBC + Oracle), a detector plug-in's boxes in the same
rows, and the `oracle-text` policy, which answers with the task oracle's action written as
the dataset's answer text.

Reference boxes are made exactly as the annotation stage makes the `boxes` rows of a prompt
asset (`boxes_from_mask` on its front view, the objects in id order), so a dinbc query at
inference reads as the training query of the same state.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict

from llara_data.annotate.boxes import boxes_from_mask
from llara_data.annotate.rows import action_row
from llara_data.episode import PromptAsset
from llara_data.policy.actions import Row
from llara_data.policy.interface import Detector, PolicyError, Query
from llara_data.policy.prompting import answer_step

STUCK = "The oracle has no action for this state."  # answered when the oracle gives up


def oracle_boxes(assets: Mapping[str, PromptAsset], names: Mapping[int, str], convention: str = "llara") -> dict[str, list[Row]]:
    """Placeholder -> the boxes rows of its reference image (front view), from its mask."""
    out = {}
    for placeholder, asset in assets.items():
        boxes = boxes_from_mask(asset.views["front"].segm, sorted(asset.object_ids), convention)
        out[placeholder] = [{**asdict(b), "name": names[b.object_id]} for b in boxes]
    return out


def detected_boxes(detector: Detector, assets: Mapping[str, PromptAsset]) -> dict[str, list[Row]]:
    """Placeholder -> a detector's boxes of its reference image (front view). An object
    image's first detection stands for its object; a scene keeps every detection by name."""
    out = {}
    for placeholder, asset in assets.items():
        single = asset.object_ids[0] if asset.kind == "object" and len(asset.object_ids) == 1 else None
        rows = []
        for i, d in enumerate(detector.detect(asset.views["front"].rgb)):
            oid = single if i == 0 else None
            rows.append({"object_id": oid, "name": d.name, "cx": d.cx, "cy": d.cy, "w": d.w, "h": d.h})
        out[placeholder] = rows
    return out


class OraclePolicy:
    """`oracle-text`: the oracle's next action as answer text, for the loop to parse back.

    A run of it checks the whole path a model's answer takes (query, answer format, parser,
    inverse mapping, rotation) against the oracle's success rate.
    """

    uses_oracle = True

    def answer(self, query: Query) -> str:
        """The answer a training sample would hold for the oracle's next step."""
        if query.oracle is None:
            raise PolicyError("the oracle-text policy needs the oracle hook (set uses_oracle = True)")
        nxt = query.oracle()
        if nxt is None:
            return STUCK
        return answer_step(query.dataset, action_row(nxt.action), nxt.object_name, query.step + 1)
