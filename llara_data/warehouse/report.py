"""The composition report: what a run's warehouse holds, as a few small tables.

Each section is one SQL query over the views, so the same numbers are one `llara-data sql`
away; the report is printed by `llara-data report` and attached to each run in Prefect.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.sql import queries

SECTIONS: dict[str, str] = {
    "episodes per task and partition": """
        SELECT task, partition, count(*) AS episodes, sum(CASE WHEN success THEN 1 ELSE 0 END) AS solved,
               sum(n_steps) AS steps
        FROM episodes GROUP BY ALL ORDER BY ALL""",
    "samples per dataset and variant": """
        SELECT dataset, variant, count(*) AS samples, count(DISTINCT episode_id) AS episodes
        FROM conversations GROUP BY ALL ORDER BY ALL""",
    "samples per training mixture": """
        SELECT config, dataset, count(*) AS samples FROM mixtures GROUP BY ALL ORDER BY ALL""",
    "template use per dataset": """
        SELECT dataset, count(DISTINCT template_id) AS templates_used, min(n) AS least_used, max(n) AS most_used
        FROM (SELECT dataset, template_id, count(*) AS n FROM conversations GROUP BY ALL)
        GROUP BY ALL ORDER BY ALL""",
    "query and answer length in characters": """
        SELECT dataset,
               min(length(human)) AS query_min, CAST(median(length(human)) AS INT) AS query_median,
               max(length(human)) AS query_max,
               min(length(gpt)) AS answer_min, CAST(median(length(gpt)) AS INT) AS answer_median,
               max(length(gpt)) AS answer_max
        FROM conversations GROUP BY ALL ORDER BY ALL""",
    "objects by shape and role": """
        SELECT shape, role, count(*) AS objects, count(DISTINCT episode_id) AS episodes
        FROM objects GROUP BY ALL ORDER BY objects DESC, shape, role""",
    "objects by texture": """
        SELECT texture, count(*) AS objects FROM objects GROUP BY ALL ORDER BY objects DESC, texture""",
    "rejects by stage": """
        SELECT stage, count(*) AS rejects, min(reason) AS example FROM rejects GROUP BY ALL ORDER BY ALL""",
}


@dataclass(frozen=True)
class Section:
    """One table of the report."""

    title: str
    columns: list[str]
    rows: list[tuple[Any, ...]]


def composition(warehouse: Warehouse) -> list[Section]:
    """Every section of the report, in order."""
    answers = queries(warehouse, list(SECTIONS.values()))
    return [Section(title, *answer) for title, answer in zip(SECTIONS, answers, strict=True)]


def to_markdown(sections: list[Section]) -> str:
    """The report as Markdown tables (for the Prefect artifact and for humans)."""
    out = []
    for s in sections:
        out += [f"## {s.title}", "", "| " + " | ".join(s.columns) + " |", "|" + "---|" * len(s.columns)]
        out += ["| " + " | ".join("" if v is None else str(v) for v in row) + " |" for row in s.rows]
        if not s.rows:
            out.append("| " + " | ".join("" for _ in s.columns) + " |")
        out.append("")
    return "\n".join(out)
