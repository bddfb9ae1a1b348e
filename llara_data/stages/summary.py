"""What a run did, as the flow hands it to the CLI, the Prefect artifacts and the logs.

One typed record instead of a dict of string keys, merged from the stages' results once
they are in (`RunSummary.of`); every reader (the console summary, the run's markdown
artifact, `runs.counts_json`, tests) reads fields.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from llara_data.stages.audit import AuditResult
    from llara_data.stages.plan import Plan
    from llara_data.stages.results import Annotated, Found, Generated, Mixed
    from llara_data.warehouse.layout import Warehouse

COMPLETED, FAILED, REJECTED = "completed", "failed", "rejected"  # rejected: no input was usable


@dataclass(frozen=True)
class RunSummary:
    """Counts of one run of `run`, `collect`, `import`, `annotate` or `generate`."""

    command: str  # e.g. "run", "import vima", "generate"
    run_id: str
    warehouse: str
    status: str = "completed"
    inputs: int = 0  # import inputs given (files, folders or episodes found in them)
    usable: int = 0  # of those, how many became episodes
    episodes: int = 0
    rejects: int = 0
    samples: dict[str, int] = field(default_factory=dict)
    mixtures: int = 0
    recording: str | None = None
    audited: list[str] = field(default_factory=list)
    simulated: int = 0  # episodes simulated (not reused from an earlier run)
    annotated: int = 0  # annotate units done
    generated: int = 0  # dataset shards generated
    mixed: int = 0  # mixture units done
    skipped: int = 0  # units whose inputs were unchanged

    @classmethod
    def of(
        cls,
        plan: Plan,
        warehouse: Warehouse,
        found: Found | None = None,
        annotated: Annotated | None = None,
        generated: Generated | None = None,
        mixed: Mixed | None = None,
    ) -> RunSummary:
        """The summary of the stages that returned (all of them, unless the run failed)."""
        works = [stage.work for stage in (annotated, generated, mixed) if stage is not None]
        usable = found.usable if found else 0
        return cls(
            command=plan.command,
            run_id=plan.config.run_id,
            warehouse=warehouse.root,
            status=REJECTED if plan.imports and not usable else COMPLETED,
            inputs=found.inputs if found else 0,
            usable=usable,
            episodes=annotated.episodes if annotated else 0,
            rejects=(found.rejects if found else 0) + (annotated.rejects if annotated else 0),
            samples=dict(generated.samples) if generated else {},
            mixtures=sum(mixed.counts.values()) if mixed else 0,
            simulated=found.simulated if found else 0,
            annotated=annotated.work.done if annotated else 0,
            generated=generated.work.done if generated else 0,
            mixed=mixed.work.done if mixed else 0,
            skipped=sum(work.skipped for work in works),
        )

    def failed(self) -> RunSummary:
        return replace(self, status=FAILED)

    def audited_by(self, result: AuditResult) -> RunSummary:
        """The summary with the run's audit recording."""
        return replace(self, recording=result.path, audited=result.episode_ids)

    def counts(self) -> dict[str, int]:
        """The run's counts as `runs.counts_json` keeps them."""
        counts = {
            "episodes": self.episodes,
            "rejects": self.rejects,
            "inputs": self.inputs,
            "usable": self.usable,
            "simulated": self.simulated,
            "annotate_done": self.annotated,
            "generate_done": self.generated,
            "mix_done": self.mixed,
            "skipped": self.skipped,
            "mixture_rows": self.mixtures,
        }
        return counts | {f"samples_{name}": n for name, n in self.samples.items()}

    def work(self) -> dict[str, int]:
        """Units done per stage, and units skipped as unchanged."""
        return {
            "simulated": self.simulated,
            "annotated": self.annotated,
            "generated": self.generated,
            "mixed": self.mixed,
            "skipped": self.skipped,
        }

    @property
    def did_work(self) -> bool:
        return bool(self.simulated or self.annotated or self.generated or self.mixed)

    def work_line(self) -> str:
        """The `Work:` line: what was done and what was unchanged."""
        done = (
            f"{self.simulated} episodes simulated, {self.annotated} shards annotated, "
            f"{self.generated} dataset shards generated, {self.skipped} units unchanged and skipped"
        )
        return done if self.did_work or not self.skipped else f"nothing changed: {self.skipped} units unchanged and skipped"

    def lines(self) -> list[str]:
        """The summary as console lines (also the run's log and artifact)."""
        out = []
        if self.samples:
            out += ["Samples per dataset:", *(f"  {name:<15} {count}" for name, count in self.samples.items())]
        if self.inputs:
            out.append(f"Inputs:    {self.inputs} given, {self.usable} usable")
        out.append(f"Episodes:  {self.episodes}   rejects: {self.rejects}")
        out.append(f"Work:      {self.work_line()}")
        out.append(f"Warehouse: {self.warehouse}")
        if self.recording:
            out.append(f"Audit:     {self.recording}   (open it: rerun {self.recording})")
        return out

    def markdown(self) -> str:
        """The run's Prefect artifact: the same facts, as markdown."""
        rows = ["| dataset | samples |", "|---|---:|", *(f"| {k} | {v} |" for k, v in self.samples.items())]
        facts = [
            f"- status: **{self.status}**",
            f"- episodes: {self.episodes}, rejects: {self.rejects}"
            + (f", inputs: {self.inputs} given, {self.usable} usable" if self.inputs else ""),
            f"- work: {self.work_line()}",
            f"- warehouse: `{self.warehouse}`",
        ]
        if self.recording:
            facts.append(f"- audit recording: `{self.recording}`")
        return "\n".join([f"# llara-data {self.command} `{self.run_id}`", "", *facts, "", *(rows if self.samples else [])])
