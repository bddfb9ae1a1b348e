"""An evaluation's results: the success table as the paper reports it, the `eval_runs` and
`eval_episodes` rows, and a Rerun recording of the evaluated episodes.

The table holds the success rate per task and partition, then the average over tasks of
each level (L1, L2, L3, L4 where asked) and the mean of those levels, as the paper's
tables do. The recording is the audit's (`audit.recording.write_audit`): each evaluated
episode with its images step by step, and beside each image the query and the policy's
answer verbatim (dataset tab "eval", variant = what became of the answer).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from llara_data.annotate.boxes import boxes_from_mask
from llara_data.annotate.rows import frame_ref
from llara_data.audit.recording import AuditEpisode, write_audit
from llara_data.datasets.samples import human
from llara_data.episode import VIEWS, Episode
from llara_data.policy.actions import Row
from llara_data.policy.loop import DROPPED, RANDOM, UNPARSED, EpisodeResult

RECORDING_DATASET = "eval"  # the conversations tab of the recording


@dataclass(frozen=True)
class Cell:
    """Solved episodes out of those run, for one task and partition."""

    solved: int
    episodes: int

    @property
    def rate(self) -> float:
        """Success rate in percent."""
        return 100.0 * self.solved / self.episodes if self.episodes else 0.0


@dataclass(frozen=True)
class SuccessTable:
    """Success per task (rows) and partition (columns), with level averages."""

    partitions: tuple[str, ...]
    cells: dict[str, dict[str, Cell]]  # task -> partition -> cell

    @classmethod
    def of(cls, results: Iterable[EpisodeResult], partitions: Sequence[str]) -> SuccessTable:
        """The table of these episodes; partitions in the order asked, those with none dropped."""
        counts: dict[str, dict[str, list[int]]] = {}
        for r in results:
            cell = counts.setdefault(r.task, {}).setdefault(r.partition, [0, 0])
            cell[0] += int(r.success)
            cell[1] += 1
        present = tuple(p for p in partitions if any(p in by_p for by_p in counts.values()))
        return cls(present, {t: {p: Cell(*c) for p, c in counts[t].items()} for t in sorted(counts)})

    def level_average(self, partition: str) -> float | None:
        """The mean over tasks of their success rate at this level."""
        rates = [by_p[partition].rate for by_p in self.cells.values() if partition in by_p]
        return sum(rates) / len(rates) if rates else None

    def mean_of_levels(self) -> float | None:
        """The mean of the level averages (the paper's "average of three levels")."""
        levels = [a for p in self.partitions if (a := self.level_average(p)) is not None]
        return sum(levels) / len(levels) if levels else None

    def rows(self) -> list[list[str]]:
        """Header, one row per task, the averages row: cells as "95.0 (19/20)"."""
        out = [["task", *self.partitions]]
        for task, by_p in self.cells.items():
            out.append([task, *(_cell(by_p.get(p)) for p in self.partitions)])
        out.append(["average", *(_percent(self.level_average(p)) for p in self.partitions)])
        return out

    def text(self) -> str:
        """The table aligned for a terminal, with the mean of levels under it."""
        rows = self.rows()
        widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
        lines = ["  ".join(c.ljust(w) for c, w in zip(r, widths, strict=True)).rstrip() for r in rows]
        lines.insert(1, "  ".join("-" * w for w in widths))
        lines.insert(len(lines) - 1, lines[1])
        lines.append(f"mean of {', '.join(self.partitions)}: {_percent(self.mean_of_levels())}")
        return "\n".join(lines)

    def markdown(self) -> str:
        """The table in Markdown (the Prefect artifact)."""
        rows = self.rows()
        lines = ["| " + " | ".join(rows[0]) + " |", "|" + "---|" * len(rows[0])]
        lines += ["| " + " | ".join(r) + " |" for r in rows[1:]]
        lines += ["", f"Mean of {', '.join(self.partitions)}: **{_percent(self.mean_of_levels())}**"]
        return "\n".join(lines)

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready: rates and counts per cell, level averages, mean of levels."""
        return {
            "success": {t: {p: asdict(c) | {"rate": c.rate} for p, c in by_p.items()} for t, by_p in self.cells.items()},
            "level_average": {p: self.level_average(p) for p in self.partitions},
            "mean_of_levels": self.mean_of_levels(),
        }


def _cell(cell: Cell | None) -> str:
    return "-" if cell is None else f"{cell.rate:.1f} ({cell.solved}/{cell.episodes})"


def _percent(value: float | None) -> str:
    return "-" if value is None else f"{value:.1f}"


def episode_row(run_id: str, r: EpisodeResult) -> Row:
    """The `eval_episodes` row of one episode."""
    trace = []
    for s in r.trace:
        a = s.action or {}
        trace.append(
            {
                "step": s.step,
                "query": s.query,
                "answer": s.answer,
                "outcome": s.outcome,
                "error": s.error,
                **{k: a.get(k) for k in ("primitive", "pick_pos", "place_pos", "rotation_deg", "pick_xy", "place_xy")},
                "moved_object_id": a.get("moved_object_id"),
                "action_prompt_id": s.action_prompt_id,
                "seconds": s.seconds,
            }
        )
    return {
        "run_id": run_id,
        "episode_id": r.episode_id,
        "task": r.task,
        "partition": r.partition,
        "seed": r.seed,
        "success": r.success,
        "failure": r.failure,
        "steps": len(r.trace),
        "max_steps": r.max_steps,
        "n_unparsed": r.count(UNPARSED),
        "n_random": r.count(RANDOM),
        "n_dropped": r.count(DROPPED),
        "seconds": r.seconds,
        "trace": trace,
    }


def _boxes(episode_id: str, episode: Episode) -> list[Row]:
    """Boxes rows of every recorded image (steps and reference images), from the masks."""
    names = {o.object_id: o.name for o in episode.objects}
    ids = sorted(names)
    images = [(str(i), obs.views, ids) for i, obs in enumerate(episode.observations)]
    images += [(n, a.views, sorted(a.object_ids)) for n, a in episode.prompt_assets.items()]
    rows = []
    for frame, views, shown in images:
        for view in VIEWS:
            for b in boxes_from_mask(views[view].segm, shown):
                rows.append({"episode_id": episode_id, "frame": frame, "view": view, "name": names[b.object_id], **asdict(b)})
    return rows


def audit_item(r: EpisodeResult) -> AuditEpisode:
    """A recorded episode as the audit logs it: its steps' actions (a dropped or random one
    says so in its label) and each step's query and answer as a conversation."""
    if r.episode is None:
        raise ValueError(f"episode {r.episode_id} was not recorded")
    actions, conversations = [], []
    for s in r.trace:
        if s.action is not None:
            label = s.action["primitive"] if s.outcome not in (DROPPED, RANDOM) else f"{s.action['primitive']} ({s.outcome})"
            actions.append(s.action | {"step": s.step, "primitive": label})
        conversations.append(
            {
                "sample_id": f"{r.episode_id}-{s.step}",
                "dataset": RECORDING_DATASET,
                "variant": s.outcome if s.error is None else f"{s.outcome}: {s.error}",
                "step": s.step,
                "frame": str(s.step),
                "images": [frame_ref(r.episode_id, "front", str(s.step))],
                "human": human(s.query),
                "gpt": s.answer,
                "template_id": s.action_prompt_id,
            }
        )
    return AuditEpisode(r.episode, r.episode_id, _boxes(r.episode_id, r.episode), actions, conversations)


def write_recording(results: Iterable[EpisodeResult], out: str | Path, run_id: str) -> str | None:
    """The recorded episodes as one `.rrd` at `out`; None (and no file) when none was recorded."""
    recorded = [r for r in results if r.episode is not None]
    if not recorded:
        return None
    name = f"llara-data eval {run_id}: {len(recorded)} episode(s)"
    return write_audit((audit_item(r) for r in recorded), out, recording_name=name)
