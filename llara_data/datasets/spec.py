"""What a dataset module declares about itself (`SPEC`), so that one module and one template
pool are all a new dataset needs: the registry (`datasets.registry`) collects the specs,
and config, the command line, imports, `check`, the mixtures it joins (`mixtures`), the
evaluation's query and answer reading (`Evaluation`) and the audit read them there.

Kept free of other `llara_data` imports: every dataset module imports it, and its bytes
go into every dataset's code digest (`stages.units.dataset_code`).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Iterator, Mapping
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, Literal

if TYPE_CHECKING:
    from llara_data.datasets.bc import PolicyState
    from llara_data.datasets.inputs import EpisodeTables
    from llara_data.datasets.samples import Context
    from llara_data.text.describe import Describer

Row = dict[str, Any]
# (the solved episodes of one shard, the run's context) -> conversations rows
Generator = Callable[["Iterable[EpisodeTables]", "Context"], Iterator[Row]]
# (a stored row, its episode, the run's describer) -> what is wrong with its answer (empty: nothing)
Checker = Callable[[Row, "EpisodeTables", "Describer"], list[str]]
Role = Literal["main", "auxiliary", "baseline", "action"]
SIMULATED_AND_VIMA = ("sim", "vima", "mcap", "lerobot")  # sources whose episodes have actions
# What a dataset's samples are made of: pick-and-place steps, object boxes in the frames,
# positions in VIMA's table frame. An import whose episodes lack one (another robot's
# LeRobot dataset without boxes) is not given the datasets that need it.
NEEDS = ("actions", "boxes", "workspace")
# The paper's auxiliary configurations, in the order the mixtures are written: a main
# dataset plus the auxiliary datasets whose spec names the configuration. "*": built from
# trajectory frames only (no reference images).
MIXTURES = ("A", "B", "C", "D", "A*", "D*")
TRAJECTORY_ONLY = "*"
DESCRIPTIONS = ("names", "boxes")  # how a query writes reference images: object names, or boxes
# (pick (x, y), place (x, y)) in the table frame (metres) and the clockwise rotation in degrees
Move = tuple[tuple[float, float], tuple[float, float], float]


@dataclass(frozen=True)
class Evaluation:
    """How a policy trained on a dataset is asked at each step and how its answer is read
    back: what `policy.prompting` needs to score a policy through this dataset's format."""

    query: Callable[[PolicyState, str, str | None], str]  # (state, description, instruction) -> query text
    read: Callable[[str], Move]  # an answer -> its first action; raises text.parse.ParseError
    write: Callable[[Row, str | None], str]  # (actions row, moved object's name) -> one step as the answers write it
    describe: str | None = None  # the description its queries use (DESCRIPTIONS); None: either, "names" unless asked
    instruction_pool: str | None = None  # the pool whose first entry ends the query; None: no instruction (no action prompt)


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
    mixtures: tuple[str, ...] = ()  # the auxiliary configurations (MIXTURES) it joins, as an auxiliary dataset
    evaluation: Evaluation | None = None  # how a policy is scored through its query and answer format
    needs: tuple[str, ...] = ("actions", "boxes")  # what its samples are made of (NEEDS)

    def __post_init__(self) -> None:
        unknown = [m for m in self.mixtures if m not in MIXTURES]
        if unknown:
            raise ValueError(f"dataset {self.name!r} joins unknown mixtures {unknown}; known: {', '.join(MIXTURES)}")
        if self.mixtures and self.role != "auxiliary":
            raise ValueError(f"dataset {self.name!r} is {self.role}: only an auxiliary dataset joins mixtures")
        if not set(self.needs) <= set(NEEDS):
            raise ValueError(f"dataset {self.name!r} needs {self.needs}; known needs: {', '.join(NEEDS)}")
        if self.evaluation is not None and self.evaluation.describe not in (None, *DESCRIPTIONS):
            raise ValueError(f"dataset {self.name!r} describes reference images by {self.evaluation.describe!r}")

    @property
    def evaluable(self) -> bool:
        """Whether a policy can be scored through this dataset's query and answer format."""
        return self.evaluation is not None

    @property
    def module(self) -> str:
        """The module defining the generator: the root of this dataset's code digest."""
        return str(getattr(self.generate, "func", self.generate).__module__)
