"""What a dataset module declares about itself (`SPEC`), so that one module and one template
pool are all a new dataset needs: the registry (`datasets.registry`) collects the specs,
and config, the command line, imports, `check`, mixtures and the audit read them there.

Kept free of other `llara_data` imports: every dataset module imports it, and its bytes
go into every dataset's code digest (`stages.units.dataset_code`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from llara_data.datasets.inputs import EpisodeTables
    from llara_data.datasets.samples import Context
    from llara_data.text.describe import Describer

Row = dict[str, Any]
# (the solved episodes of one shard, the run's context) -> conversations rows
Generator = Callable[["Iterable[EpisodeTables]", "Context"], Iterator[Row]]
# (a stored row, its episode, the run's describer) -> what is wrong with its answer (empty: nothing)
Checker = Callable[[Row, "EpisodeTables", "Describer"], list[str]]
Role = Literal["main", "auxiliary", "baseline", "action"]
SIMULATED_AND_VIMA = ("sim", "vima", "mcap")  # sources whose episodes have actions


@dataclass(frozen=True)
class DatasetSpec:
    """One dataset, as the rest of the package sees it.

    `rank` orders the listings (`registry.DATASETS`, import defaults, help), and so the
    default datasets a run id is computed from; `audit_rank` orders the audit's tabs
    (policy datasets first). The shipped ranks leave gaps for a new dataset to go anywhere.
    """

    name: str  # the `conversations.dataset` value
    generate: Generator
    check: Checker
    summary: str  # one line for the command-line help
    role: Role  # main (behaviour cloning, mixtures' base), auxiliary (mixtures' extras), baseline, action
    rank: int
    audit_rank: int
    pools: tuple[str, ...] = ()  # the template pools it reads (files under schemas/templates/)
    variants: Mapping[str, Generator] = field(default_factory=dict)  # "no-history" -> generator; runs as "name:no-history"
    sources: tuple[str, ...] = SIMULATED_AND_VIMA  # the run sources whose default datasets include it
    evaluable: bool = False  # a policy can be scored through this dataset's query and answer format

    @property
    def module(self) -> str:
        """The module defining the generator: the root of this dataset's code digest."""
        return str(getattr(self.generate, "func", self.generate).__module__)
