"""Importers: data from outside the simulator into the same MCAP + warehouse path.

- `vima`: VIMA-Data episodes (folders or the dataset zip, read in place by `zip_archive`),
  loaded with a restricted unpickler (`safe_pickle`) that never runs code from a pickle;
- `coco`: images with COCO-format boxes (e.g. a detector's output) as one-frame episodes
  (the rotation and put-on-top datasets built from those boxes are datasets of their own:
  `llara_data.datasets.coco_rotation`, `coco_put_on_top`).

An importer yields one result per input, an episode or a reject with its reason, and
`record_results` writes the episodes as `<warehouse>/mcap/<task>/<episode_id>.mcap`.
"""

from llara_data.importers.coco import import_coco, iter_coco_episodes
from llara_data.importers.results import Imported, ImportResult, ImportSummary, Rejected, record_results
from llara_data.importers.vima import (
    VimaSource,
    find_vima_episodes,
    import_vima,
    import_vima_sources,
    iter_vima_episodes,
    load_vima_episode,
)

__all__ = [
    "ImportResult",
    "ImportSummary",
    "Imported",
    "Rejected",
    "VimaSource",
    "find_vima_episodes",
    "import_coco",
    "import_vima",
    "import_vima_sources",
    "iter_coco_episodes",
    "iter_vima_episodes",
    "load_vima_episode",
    "record_results",
]
