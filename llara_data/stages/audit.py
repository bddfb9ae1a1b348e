"""Audit: a seeded sample of a warehouse's episodes, and any asked for by id, with their rows,
as one Rerun recording.

`audit_warehouse` is the whole stage: it reads the warehouse tables (episodes, boxes, actions,
conversations) and each chosen episode's MCAP, and writes the `.rrd`; `llara-data audit`
(`llara_data_cli.audit`) calls it on any episodes. The run flow makes its recording of its
own episodes from its uncommitted rows while it mixes (`make_audit`), and writes it once
its tables are committed.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc

from llara_data import storage
from llara_data.audit import DEFAULT_EPISODES
from llara_data.audit.recording import AuditEpisode, dataset_sort_key, record_audit
from llara_data.ids import stable_id, stable_seed
from llara_data.record import read_cameras, read_episode
from llara_data.warehouse.attempt import Tables
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data.warehouse.tables import SCHEMAS

MIN_ID_PREFIX = 4  # shortest id prefix accepted for --episode, as git takes short hashes

LIST_IDS_HINT = 'llara-data sql "SELECT episode_id, task, partition, n_steps FROM episodes" --warehouse {warehouse}'


@dataclass(frozen=True)
class AuditResult:
    """What an audit wrote: enough for a run summary, a Prefect artifact or a CLI line."""

    path: str  # the recording's location: a local path or a URL
    episodes: list[dict[str, Any]]  # in recording order: episode_id, task, partition, seed, n_steps, success
    samples: dict[str, int] = field(default_factory=dict)  # conversations in the recording, per dataset
    datasets: list[str] | None = None  # the dataset filter asked for (None: every dataset)
    all_there_are: bool = False  # the sample asked for more episodes than there were: it took them all

    @property
    def episode_ids(self) -> list[str]:
        return [e["episode_id"] for e in self.episodes]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready, for the run summary."""
        return {
            "path": str(self.path),
            "episodes": self.episodes,
            "samples": self.samples,
            "datasets": self.datasets,
            "all_there_are": self.all_there_are,
        }

    def markdown(self) -> str:
        """A short markdown section (for the run's Prefect artifact): the file, how to open it,
        and one table row per audited episode."""
        lines = [
            f"Audit recording: `{self.path}` (open it: `rerun {self.path}`, or "
            f"`llara-data audit --episode ID --spawn` for one episode)",
            "",
            "| episode | task | partition | seed | steps | success |",
            "|---|---|---|---|---|---|",
        ]
        lines += [
            f"| `{e['episode_id']}` | {e['task']} | {e['partition']} | {e['seed']} | {e['n_steps']} | {e['success']} |"
            for e in self.episodes
        ]
        if self.samples:
            lines += ["", "Conversations in the recording: " + ", ".join(f"{k} {v}" for k, v in self.samples.items())]
        return "\n".join(lines)


@dataclass(frozen=True)
class AuditRecording:
    """An audit made but not written yet: its result (`path` is where it goes) and its bytes."""

    result: AuditResult
    data: bytes

    def write(self) -> AuditResult:
        """Write the recording to its path, atomically; its result."""
        storage.write_bytes(self.result.path, self.data)
        return self.result


def sample_episodes(episodes: list[dict], n: int, seed: int) -> list[dict]:
    """`n` episodes spread over tasks and, within a task, over partitions, chosen by the seed
    alone (not by the order the rows come in).

    Tasks take turns (in a seeded order); each task's turn takes the next episode of its next
    partition (partitions also take turns in a seeded order); within a partition episodes come
    in a seeded random order. So 3 episodes from 3 tasks are one per task, and 4 from one task
    with 4 partitions are one per partition.
    """
    if n <= 0:
        return []
    rng = np.random.default_rng(stable_seed("audit", seed))
    groups: dict[str, dict[str, list[dict]]] = {}
    for ep in sorted(episodes, key=lambda e: e["episode_id"]):
        groups.setdefault(str(ep["task"]), {}).setdefault(str(ep.get("partition")), []).append(ep)
    tasks = []
    for task in sorted(groups):
        partitions = sorted(groups[task])
        queues = [[groups[task][p][i] for i in rng.permutation(len(groups[task][p]))] for p in partitions]
        tasks.append([queues[i] for i in rng.permutation(len(queues))])
    tasks = [tasks[i] for i in rng.permutation(len(tasks))]
    chosen: list[dict] = []
    turn = [0] * len(tasks)  # the next partition of each task
    while len(chosen) < n and any(any(q) for q in tasks):
        for t, queues in enumerate(tasks):
            if len(chosen) == n:
                break
            for _ in range(len(queues)):
                queue = queues[turn[t] % len(queues)]
                turn[t] += 1
                if queue:
                    chosen.append(queue.pop(0))
                    break
    return chosen


def resolve_ids(episodes: list[dict], wanted: Sequence[str], warehouse: Warehouse) -> list[dict]:
    """The episodes asked for by id (or a unique prefix of at least 4 characters), in the order
    asked, each once. Raises ValueError naming every id that matches none, or several."""
    by_id = {e["episode_id"]: e for e in episodes}
    chosen: list[dict] = []
    unknown: list[str] = []
    ambiguous: list[str] = []
    for raw in wanted:
        text = raw.strip()
        if text in by_id:
            match = by_id[text]
        else:
            matches = [i for i in sorted(by_id) if len(text) >= MIN_ID_PREFIX and i.startswith(text)]
            if len(matches) > 1:
                ambiguous.append(f"{text!r} (matches {', '.join(matches[:5])}{', ...' if len(matches) > 5 else ''})")
                continue
            if not matches:
                short = len(text) < MIN_ID_PREFIX and any(i.startswith(text) for i in by_id)
                unknown.append(f"{text!r}{f' (a prefix needs {MIN_ID_PREFIX}+ characters)' if short else ''}")
                continue
            match = by_id[matches[0]]
        if match not in chosen:
            chosen.append(match)
    problems = []
    if unknown:
        problems.append(f"unknown episode id{'s' if len(unknown) > 1 else ''} {', '.join(unknown)}")
    if ambiguous:
        problems.append(f"ambiguous episode id prefix{'es' if len(ambiguous) > 1 else ''} {', '.join(ambiguous)}")
    if problems:
        raise ValueError(
            f"{'; '.join(problems)} in warehouse {warehouse} ({len(by_id)} episodes); "
            f"list them with: {LIST_IDS_HINT.format(warehouse=warehouse)}"
        )
    return chosen


def choose_episodes(episodes: list[dict], n: int, seed: int, wanted: Sequence[str], warehouse: Warehouse) -> list[dict]:
    """The episodes asked for by id, then `n` more sampled (`sample_episodes`) from the rest."""
    asked = resolve_ids(episodes, wanted, warehouse)
    taken = {e["episode_id"] for e in asked}
    return asked + sample_episodes([e for e in episodes if e["episode_id"] not in taken], n, seed)


def _read_of(
    of: Tables,
    name: str,
    columns: list[str] | None = None,
    episode_ids: Sequence[str] | None = None,
    datasets: Sequence[str] | None = None,
) -> pa.Table:
    """A table's rows (as committed, or as of a run's attempt), file by file keeping only
    some columns, or the rows of some episodes (and datasets): a run audits a few episodes,
    and its tables grow with every episode, so memory stays one file's whatever the
    warehouse's size (same rows, same order)."""
    kept = []
    for f in of.files_as_of(name):
        table = storage.read_parquet(f, schema=SCHEMAS[name], partitioning=None, columns=columns)
        if episode_ids is not None:
            table = table.filter(pc.is_in(table["episode_id"], value_set=pa.array(list(episode_ids), pa.string())))
        if datasets is not None:
            table = table.filter(pc.is_in(table["dataset"], value_set=pa.array(list(datasets), pa.string())))
        kept.append(table)
    if not kept:
        empty = SCHEMAS[name].empty_table()
        return empty.select(columns) if columns else empty
    return pa.concat_tables(kept)


def _rows_by_episode(table: pa.Table, ids: Sequence[str]) -> dict[str, list[dict]]:
    """The table's rows of the given episodes, grouped by episode id (filtered in Arrow first,
    so a large table is never turned into Python objects whole)."""
    grouped: dict[str, list[dict]] = {i: [] for i in ids}
    if table.num_rows:
        table = table.filter(pc.is_in(table["episode_id"], value_set=pa.array(list(ids), pa.string())))
        for row in table.to_pylist():
            grouped[row["episode_id"]].append(row)
    return grouped


def _mcap_file(warehouse: Warehouse, row: dict) -> str:
    """The episode's MCAP file: its recorded location (relative to the warehouse root; older
    warehouses stored absolute paths), else where the warehouse layout puts it."""
    recorded = row.get("mcap_path")
    candidates = [warehouse.resolve(recorded)] if recorded else []
    candidates.append(warehouse.mcap_path(row["task"], row["episode_id"]))
    for path in candidates:
        if storage.is_file(path):
            return path
    tried = ", ".join(str(p) for p in candidates)
    raise ValueError(f"episode {row['episode_id']}: its MCAP file is missing (looked at {tried})")


def default_audit_name(episode_ids: Sequence[str], datasets: Sequence[str] | None) -> str:
    """A name for a recording not tied to a run: derived from what it holds, so the same
    selection writes the same file again rather than a new one."""
    if len(episode_ids) == 1 and not datasets:
        return f"episode-{episode_ids[0]}"
    return f"audit-{stable_id('audit', *episode_ids, '|', *(datasets or ()), length=12)}"


def audit_warehouse(of: Tables, **options: Any) -> AuditResult:
    """`make_audit` with these options, written to its path."""
    return make_audit(of, **options).write()


def make_audit(
    of: Tables,
    *,
    episodes: int | None = None,
    episode_ids: Sequence[str] = (),
    datasets: Sequence[str] | None = None,
    seed: int = 0,
    out: str | Path | None = None,
    candidates: Sequence[str] | None = None,
    recording_name: str | None = None,
) -> AuditRecording:
    """One `.rrd` of the episodes asked for by id plus `episodes` more sampled by `seed`
    (default: 3 when no id is given, else none), with their conversations of `datasets` (default
    all), for `out` (default `<warehouse>/audit/<name>.rrd`, see `default_audit_name`).

    `candidates` limits the choice to those episode ids (a run audits its own episodes);
    `of` a run's attempt reads its uncommitted rows instead of the current ones. Raises
    ValueError with a one-line message for anything the caller asked wrongly: no episodes in
    the warehouse, an unknown or ambiguous id, an unknown dataset, a negative count.
    """
    warehouse = of.warehouse
    if episodes is None:
        episodes = 0 if episode_ids else DEFAULT_EPISODES
    if episodes < 0:
        raise ValueError(f"the number of episodes to audit must be 0 or more, got {episodes}")
    if episodes == 0 and not episode_ids:
        raise ValueError("nothing to audit: ask for a number of episodes or an episode id")
    table = read_table(of, "episodes")
    if candidates is not None:
        table = table.filter(pc.is_in(table["episode_id"], value_set=pa.array(list(candidates), pa.string())))
    rows = table.to_pylist()
    if not rows:
        where = "among the given candidates" if candidates is not None else f"in warehouse {warehouse}"
        raise ValueError(f"no episodes {where}; make some with: llara-data run --warehouse {warehouse}")
    chosen = choose_episodes(rows, episodes, seed, episode_ids, warehouse)
    ids = [e["episode_id"] for e in chosen]
    all_there_are = len(chosen) < len(resolve_ids(rows, episode_ids, warehouse)) + episodes

    present = _read_of(of, "conversations", ["dataset"]) if datasets else None
    wanted_datasets = _check_datasets(present, datasets, warehouse)
    conversations = _read_of(of, "conversations", episode_ids=ids, datasets=wanted_datasets)
    talks = _rows_by_episode(conversations, ids)
    boxes = _rows_by_episode(_read_of(of, "boxes", episode_ids=ids), ids)
    actions = _rows_by_episode(_read_of(of, "actions", episode_ids=ids), ids)
    files = {e["episode_id"]: _mcap_file(warehouse, e) for e in chosen}  # all checked before writing

    samples: dict[str, int] = {}
    for rows_of_episode in talks.values():
        for row in rows_of_episode:
            samples[row["dataset"]] = samples.get(row["dataset"], 0) + 1
    samples = {k: samples[k] for k in sorted(samples, key=dataset_sort_key)}

    def items() -> Iterator[AuditEpisode]:
        for e in chosen:
            eid = e["episode_id"]
            yield AuditEpisode(
                episode=read_episode(files[eid], keep_encoded=True),  # logged as the stored bytes
                episode_id=eid,
                boxes=boxes[eid],
                actions=sorted(actions[eid], key=lambda r: r["step"]),
                conversations=talks[eid],
                cameras=read_cameras(files[eid]),
            )

    target = str(out) if out is not None else warehouse.audit_path(default_audit_name(ids, wanted_datasets))
    name = recording_name or f"llara-data audit: {len(ids)} episode(s)" + (
        f", {', '.join(wanted_datasets)}" if wanted_datasets else ""
    )
    data = record_audit(items(), recording_name=name)
    keys = ("episode_id", "task", "partition", "seed", "n_steps", "success")
    result = AuditResult(
        path=storage.location(target),
        episodes=[{k: e.get(k) for k in keys} for e in chosen],
        samples=samples,
        datasets=wanted_datasets,
        all_there_are=all_there_are,
    )
    return AuditRecording(result, data)


def _check_datasets(conversations: pa.Table | None, datasets: Sequence[str] | None, warehouse: Warehouse) -> list[str] | None:
    """The dataset filter, checked against the datasets the warehouse holds (None: no filter)."""
    if datasets is None or conversations is None:
        return None
    names = [d.strip() for d in datasets if d.strip()]
    if not names:
        return None
    present = sorted(set(conversations["dataset"].to_pylist()), key=dataset_sort_key) if conversations.num_rows else []
    missing = [n for n in names if n not in present]
    if missing:
        have = ", ".join(present) if present else "none"
        raise ValueError(
            f"no conversations of dataset{'s' if len(missing) > 1 else ''} {', '.join(missing)} "
            f"in warehouse {warehouse}; it has: {have}"
        )
    return sorted(dict.fromkeys(names), key=dataset_sort_key)
