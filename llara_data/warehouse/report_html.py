"""The composition report as one self-contained HTML page of charts, for people who would
rather look than read: `llara-data report --html FILE`.

Every chart is one SQL query over the warehouse views (aggregated in DuckDB, so the page
stays small whatever the warehouse holds), drawn with Plotly. The page carries Plotly's
JavaScript inline and each chart's data as JSON beside it, so it opens from disk, mailed or
offline, and fetches nothing; the report's tables (`report.composition`) follow the charts.
Written to a temporary name and renamed, like every other output.
"""

from __future__ import annotations

import html
import os
from collections import defaultdict
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import duckdb
import plotly.graph_objects as go
from plotly.colors import qualitative
from plotly.offline import get_plotlyjs
from plotly.subplots import make_subplots

from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.report import Section, composition
from llara_data.warehouse.sql import SqlError, connect

HISTOGRAM_BINS = 20
COLORS = qualitative.Dark24  # enough distinct colours for every task and dataset
BOX_BIN_PX = 4
PLOTLY_SCRIPT_ID = "plotly-js"  # the inlined library; everything else on the page is ours
_CONFIG = {"displaylogo": False, "responsive": True, "modeBarButtonsToRemove": ["sendDataToCloud"]}

CHART_SQL: dict[str, str] = {
    "samples": """
        SELECT dataset, task, count(*) AS samples FROM conversations GROUP BY ALL ORDER BY ALL""",
    "answer_lengths": f"""
        WITH s AS (SELECT dataset, length(gpt) AS n FROM conversations),
             r AS (SELECT dataset, min(n) AS lo, greatest((max(n) - min(n)) / {HISTOGRAM_BINS}.0, 1.0) AS width
                   FROM s GROUP BY ALL)
        SELECT dataset, CAST(lo + b * width AS INT) AS from_chars, CAST(lo + (b + 1) * width AS INT) AS to_chars,
               count(*) AS samples
        FROM (SELECT s.dataset, lo, width, least(floor((n - lo) / width), {HISTOGRAM_BINS - 1}) AS b
              FROM s JOIN r USING (dataset))
        GROUP BY ALL ORDER BY ALL""",
    "shapes": """
        SELECT shape, role, count(*) AS objects FROM objects GROUP BY ALL ORDER BY ALL""",
    "textures": """
        SELECT texture, role, count(*) AS objects FROM objects GROUP BY ALL ORDER BY ALL""",
    "templates": """
        SELECT dataset, template_id, count(*) AS samples FROM conversations
        WHERE template_id IS NOT NULL GROUP BY ALL ORDER BY ALL""",
    "box_sizes": f"""
        SELECT {BOX_BIN_PX} * ((x2 - x1 + 1) // {BOX_BIN_PX}) AS width_px,
               {BOX_BIN_PX} * ((y2 - y1 + 1) // {BOX_BIN_PX}) AS height_px, count(*) AS boxes
        FROM boxes WHERE view = 'front' GROUP BY ALL ORDER BY ALL""",
    "spatial_words": """
        SELECT axis, word, count(*) AS relations FROM (
            SELECT 'horizontal' AS axis,
                   unnest(regexp_extract_all(gpt, ' is (left|right|horizontally containing) and ', 1)) AS word
            FROM conversations WHERE dataset = 'spa'
            UNION ALL
            SELECT 'vertical', unnest(regexp_extract_all(gpt, ' and (top|bottom|vertically containing) from ', 1))
            FROM conversations WHERE dataset = 'spa')
        GROUP BY ALL ORDER BY ALL""",
    "temporal_words": """
        SELECT word, count(*) AS relations FROM (
            SELECT unnest(regexp_extract_all(gpt, '(moves far away from|moves closer to|does not change)', 1)) AS word
            FROM conversations WHERE dataset = 'temp')
        GROUP BY ALL ORDER BY ALL""",
}


@dataclass(frozen=True)
class Chart:
    """One chart of the page: its anchor id, its heading, and what it shows."""

    key: str
    title: str
    note: str


CHARTS = [
    Chart("samples", "Samples per dataset and task", "Training samples of each dataset, stacked by the task they came from."),
    Chart("answer_lengths", "Answer length per dataset", f"Characters in the answer (gpt turn), {HISTOGRAM_BINS} bins each."),
    Chart("shapes", "Objects by shape", "Objects in the episodes, by shape, stacked by role."),
    Chart("textures", "Objects by texture", "Objects in the episodes, by texture, stacked by role."),
    Chart("templates", "Template use", "Samples per query template of each dataset: an even row is an even draw."),
    Chart("box_sizes", "Box sizes (front view)", f"Oracle boxes by width and height in pixels ({BOX_BIN_PX} px bins)."),
    Chart("spatial_words", "Spatial-relation words (spa)", "How often each relation word is the answer, per axis."),
    Chart("temporal_words", "Temporal-relation words (temp)", "How often each change of distance is the answer."),
]


def _rows(con: duckdb.DuckDBPyConnection, key: str) -> list[dict[str, Any]]:
    try:
        result = con.execute(CHART_SQL[key])
        columns = [d[0] for d in result.description or []]
        return [dict(zip(columns, row, strict=True)) for row in result.fetchall()]
    except duckdb.Error as exc:
        raise SqlError(str(exc).splitlines()[0]) from None


def _stacked(rows: list[dict[str, Any]], x: str, stack: str, y: str, x_title: str, y_title: str) -> go.Figure:
    """Bars of `y` per `x`, one trace per value of `stack`; x sorted by total, largest first."""
    totals: dict[str, int] = defaultdict(int)
    by_stack: dict[str, dict[str, int]] = defaultdict(dict)
    for row in rows:
        totals[str(row[x])] += row[y]
        by_stack[str(row[stack])][str(row[x])] = row[y]
    order = sorted(totals, key=lambda k: (-totals[k], k))
    bars = [go.Bar(name=name, x=order, y=[values.get(k, 0) for k in order]) for name, values in sorted(by_stack.items())]
    fig = go.Figure(bars)
    fig.update_layout(barmode="stack", xaxis_title=x_title, yaxis_title=y_title, legend_title_text=stack)
    return fig


def _answer_lengths(rows: list[dict[str, Any]]) -> go.Figure:
    datasets = sorted({r["dataset"] for r in rows})
    columns = 4
    n_rows = max(1, -(-len(datasets) // columns))
    fig = make_subplots(rows=n_rows, cols=columns, subplot_titles=datasets, vertical_spacing=0.5 / n_rows)
    for i, dataset in enumerate(datasets):
        mine = [r for r in rows if r["dataset"] == dataset]
        fig.add_trace(
            go.Bar(
                name=dataset,
                x=[(r["from_chars"] + r["to_chars"]) / 2 for r in mine],
                width=[max(r["to_chars"] - r["from_chars"], 1) for r in mine],
                y=[r["samples"] for r in mine],
                customdata=[[r["from_chars"], r["to_chars"]] for r in mine],
                hovertemplate="%{customdata[0]}-%{customdata[1]} chars: %{y} samples<extra></extra>",
                showlegend=False,
            ),
            row=i // columns + 1,
            col=i % columns + 1,
        )
    fig.update_layout(height=max(320, 230 * n_rows), bargap=0.05)
    return fig


def _templates(rows: list[dict[str, Any]]) -> go.Figure:
    datasets = sorted({r["dataset"] for r in rows})
    ids = sorted({int(r["template_id"]) for r in rows})
    cells = {(r["dataset"], int(r["template_id"])): r["samples"] for r in rows}
    fig = go.Figure(
        go.Heatmap(
            x=[str(i) for i in ids],
            y=datasets,
            z=[[cells.get((d, i)) for i in ids] for d in datasets],
            colorscale="Viridis",
            colorbar_title_text="samples",
            hovertemplate="%{y} template %{x}: %{z} samples<extra></extra>",
        )
    )
    fig.update_layout(xaxis_title="template id", yaxis_title="dataset", height=max(320, 40 * len(datasets) + 160))
    fig.update_yaxes(autorange="reversed")
    return fig


def _box_sizes(rows: list[dict[str, Any]]) -> go.Figure:
    fig = go.Figure(
        go.Scatter(
            x=[r["width_px"] for r in rows],
            y=[r["height_px"] for r in rows],
            mode="markers",
            marker={"size": [6 + 3 * r["boxes"] ** 0.5 for r in rows], "color": [r["boxes"] for r in rows],
                    "colorscale": "Viridis", "showscale": True, "colorbar": {"title": {"text": "boxes"}}},
            customdata=[[r["width_px"] + BOX_BIN_PX - 1, r["height_px"] + BOX_BIN_PX - 1, r["boxes"]] for r in rows],
            hovertemplate="%{x}-%{customdata[0]} x %{y}-%{customdata[1]} px: %{customdata[2]} boxes<extra></extra>",
        )
    )  # fmt: skip
    fig.update_layout(xaxis_title="width (px)", yaxis_title="height (px)")
    return fig


SPATIAL_WORDS = {
    "horizontal": ("left", "right", "horizontally containing"),
    "vertical": ("top", "bottom", "vertically containing"),
}


def _spatial(rows: list[dict[str, Any]]) -> go.Figure:
    """One bar group per axis, its words in a fixed order: a balanced generator shows two even groups."""
    counts = {(r["axis"], r["word"]): r["relations"] for r in rows}
    fig = go.Figure(
        [go.Bar(name=axis, x=list(words), y=[counts.get((axis, w), 0) for w in words]) for axis, words in SPATIAL_WORDS.items()]
    )
    fig.update_layout(xaxis_title="relation word", yaxis_title="answers", legend_title_text="axis")
    return fig


def _temporal(rows: list[dict[str, Any]]) -> go.Figure:
    fig = go.Figure(go.Bar(x=[r["word"] for r in rows], y=[r["relations"] for r in rows]))
    fig.update_layout(xaxis_title="relation", yaxis_title="answers")
    return fig


FIGURES: dict[str, Callable[[list[dict[str, Any]]], go.Figure]] = {
    "samples": lambda rows: _stacked(rows, "dataset", "task", "samples", "dataset", "samples"),
    "answer_lengths": _answer_lengths,
    "shapes": lambda rows: _stacked(rows, "shape", "role", "objects", "shape", "objects"),
    "textures": lambda rows: _stacked(rows, "texture", "role", "objects", "texture", "objects"),
    "templates": _templates,
    "box_sizes": _box_sizes,
    "spatial_words": _spatial,
    "temporal_words": _temporal,
}

_STYLE = """
body { font-family: system-ui, sans-serif; margin: 24px auto; max-width: 1200px; color: #222; }
h1 { margin-bottom: 4px; } nav a { margin-right: 12px; } p.note { color: #555; margin-top: 0; }
section { margin: 28px 0; } .empty { color: #888; font-style: italic; }
table { border-collapse: collapse; margin: 8px 0 20px; font-size: 13px; }
th, td { border: 1px solid #ccc; padding: 3px 8px; text-align: left; } th { background: #f2f2f2; }
"""


def _table_html(section: Section) -> str:
    head = "".join(f"<th>{html.escape(c)}</th>" for c in section.columns)
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape('' if v is None else str(v))}</td>" for v in row) + "</tr>" for row in section.rows
    )
    return f"<h3>{html.escape(section.title)}</h3><table><tr>{head}</tr>{body}</table>"


def render_html(warehouse: Warehouse, title: str = "llara-data composition report") -> str:
    """The whole page: a heading, one section per chart (or a line saying it has no data),
    then the report's tables."""
    parts = []
    con = connect(warehouse)  # one connection for every chart: opening one builds the views
    try:
        rows_by_chart = {chart.key: _rows(con, chart.key) for chart in CHARTS}
    finally:
        con.close()
    for chart in CHARTS:
        rows = rows_by_chart[chart.key]
        if rows:
            fig = FIGURES[chart.key](rows)
            fig.update_layout(template="plotly_white", colorway=COLORS, margin={"t": 40, "l": 60, "r": 20, "b": 60})
            body = fig.to_html(full_html=False, include_plotlyjs=False, config=_CONFIG, div_id=f"chart-{chart.key}")
        else:
            body = '<p class="empty">No data for this chart in the warehouse.</p>'
        parts.append(
            f'<section id="{chart.key}" data-chart="{chart.key}"><h2>{html.escape(chart.title)}</h2>'
            f'<p class="note">{html.escape(chart.note)}</p>{body}</section>'
        )
    nav = " ".join(f'<a href="#{c.key}">{html.escape(c.title)}</a>' for c in CHARTS)
    tables = "".join(_table_html(s) for s in composition(warehouse))
    return (
        f'<!DOCTYPE html><html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>'
        f'<style>{_STYLE}</style><script id="{PLOTLY_SCRIPT_ID}">{get_plotlyjs()}</script></head><body>'
        f'<h1>{html.escape(title)}</h1><p class="note">Warehouse: {html.escape(str(warehouse))}</p>'
        f'<nav>{nav} <a href="#tables">Tables</a></nav>{"".join(parts)}'
        f'<section id="tables"><h2>Tables</h2>{tables}</section></body></html>\n'
    )


def write_html(warehouse: Warehouse, out: Path) -> Path:
    """Write the page to `out` (through a temporary name beside it) and return `out`."""
    page = render_html(warehouse)
    tmp = out.parent / f".{out.name}.{os.getpid()}.tmp"
    try:
        tmp.write_text(page, encoding="utf-8")
        os.replace(tmp, out)
    finally:
        tmp.unlink(missing_ok=True)
    return out
