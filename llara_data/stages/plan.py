"""A run's plan: what one configuration does, decided once before any work, so that the
flow reads as the order of its stages and no stage asks the configuration again what kind
of run it is in.

`llara-data run`, `collect`, `import`, `annotate` and `generate` are all one pipeline with a
different configuration (`RunConfig.source` and `.stage`); the plan is where that
difference is decided: where the episodes come from, whether they are annotated, which
datasets are generated over which parts, whether mixtures are made, what is audited.
"""

from __future__ import annotations

from dataclasses import dataclass

from llara_data.config import RunConfig
from llara_data.datasets.registry import MAIN_DATASETS
from llara_data.warehouse.holdings import datasets_by_part
from llara_data.warehouse.layout import Warehouse

SIMULATOR, IMPORT, WAREHOUSE, ANNOTATED = "simulator", "import", "warehouse", "annotated"


@dataclass(frozen=True)
class Plan:
    """What a run of `config` does."""

    config: RunConfig
    command: str  # what the summary header and the artifacts call it: run, collect, import vima, annotate, generate
    episodes: str  # where from: SIMULATOR, IMPORT, WAREHOUSE (its MCAP files) or ANNOTATED (its annotated parts as they are)
    datasets: tuple[str, ...]  # generated over the annotated parts (none: the run ends with its annotations)
    redo_held: bool  # each dataset the warehouse holds is redone over the parts it was made from (`generate`)
    mixes: bool  # a main dataset is generated: the training mixtures are made of what was
    audit: int  # episodes of the run's own in its Rerun recording
    workers: int  # worker processes (one where a Dask cluster runs the work)

    @classmethod
    def of(cls, config: RunConfig) -> Plan:
        if config.source == "warehouse":
            command, episodes = config.stage, WAREHOUSE if config.stage == "annotate" else ANNOTATED
        elif config.source == "sim":
            command, episodes = "run" if config.datasets else "collect", SIMULATOR
        else:
            command, episodes = f"import {config.source}", IMPORT
        return cls(
            config=config,
            command=command,
            episodes=episodes,
            datasets=config.datasets,
            redo_held=config.stage == "generate",
            mixes=any(name.split(":")[0] in MAIN_DATASETS for name in config.datasets),
            audit=config.audit_episodes,
            workers=config.workers if config.runner == "local" else 1,
        )

    @property
    def annotates(self) -> bool:
        """Whether the run annotates the episodes it found (else it takes the warehouse's annotations)."""
        return self.episodes != ANNOTATED

    @property
    def imports(self) -> bool:
        """An import: its inputs are counted, and a run with none usable is `rejected`."""
        return self.episodes == IMPORT

    def parts_to_generate(self, warehouse: Warehouse, annotate_keys: dict[str, str]) -> dict[str, dict[str, str]]:
        """dataset -> the annotated parts (part -> annotate key) it is generated over: every
        one, except that over a warehouse alone (`generate`) a dataset the warehouse already
        holds is redone over the parts it was made from."""
        held = datasets_by_part(warehouse) if self.redo_held else {}
        return {name: {p: k for p, k in annotate_keys.items() if name not in held or p in held[name]} for name in self.datasets}

    def header(self) -> str:
        """The line a command prints before it starts, e.g. "llara-data run 5e82...: rotate x 4 episodes"."""
        config = self.config
        if self.episodes == SIMULATOR:
            what = f"{', '.join(config.tasks)} x {config.episodes_per_task} episodes"
        elif self.episodes == ANNOTATED:
            what = ", ".join(config.datasets)
        elif self.episodes == WAREHOUSE:
            what = "every MCAP file it holds"
        else:
            what = f"{len(config.inputs)} input{'s' * (len(config.inputs) != 1)}"
        return f"llara-data {self.command} {config.run_id}: {what}"
