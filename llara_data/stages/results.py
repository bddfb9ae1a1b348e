"""What each stage of a run returns: typed results that pass from stage to stage and are
merged into the run's summary at the end (`stages.summary.RunSummary.of`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from llara_data import storage
from llara_data.stages.units import Unit, Work
from llara_data.warehouse.holdings import annotated_parts, mcaps_by_part
from llara_data.warehouse.layout import Warehouse

if TYPE_CHECKING:
    from llara_data.stages.waves import Handle, PartAnnotation


@dataclass(frozen=True)
class Found:
    """The episodes a run works on, collected, imported or held: MCAP locations by part, the
    parts annotated (or under way) while they were collected, and what finding them cost."""

    parts: dict[str, list[str]] = field(default_factory=dict)
    annotations: dict[str, Handle[PartAnnotation]] = field(default_factory=dict)
    simulated: int = 0  # episodes simulated (not reused from an earlier run)
    inputs: int = 0  # import inputs given
    usable: int = 0  # of those, how many became (or already were) episodes
    rejects: int = 0  # import inputs that could not be used

    @property
    def episode_ids(self) -> list[str]:
        """Every episode found, by id (its MCAP file's name): what the run's audit samples from."""
        return [storage.basename(p).removesuffix(".mcap") for paths in self.parts.values() for p in paths]


@dataclass(frozen=True)
class Annotated:
    """The annotated parts (part -> its annotation's key), their episodes and rejects."""

    keys: dict[str, str]
    episodes: int = 0
    rejects: int = 0
    work: Work = field(default_factory=Work)

    @classmethod
    def held(cls, warehouse: Warehouse) -> Annotated:
        """The warehouse's annotated parts as they are (what `generate` alone works from):
        their keys, and how many episodes they hold."""
        keys = annotated_parts(warehouse)
        return cls(keys, episodes=sum(len(paths) for part, paths in mcaps_by_part(warehouse).items() if part in keys))


@dataclass(frozen=True)
class Generated:
    """Samples per dataset, and the dataset shards done or kept."""

    samples: dict[str, int]
    work: Work = field(default_factory=Work)


@dataclass(frozen=True)
class Mixed:
    """Rows per training mixture."""

    counts: dict[str, int]
    work: Work = field(default_factory=Work)


def units_of(*stages: Annotated | Generated | Mixed | None) -> dict[str, Unit]:
    """The units of work the stages did or kept: what a completed run's commit records."""
    return {name: unit for stage in stages if stage is not None for name, unit in stage.work.units.items()}
