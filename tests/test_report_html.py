"""The HTML composition report: every chart on the page with its data inside, nothing fetched."""

from __future__ import annotations

import json
import re
from collections import Counter
from html.parser import HTMLParser
from pathlib import Path

import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.stages.generate import generate_unit
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.report_html import CHARTS, PLOTLY_SCRIPT_ID, render_html
from llara_data.warehouse.sql import query
from llara_data.warehouse.views import publish_views
from llara_data_cli import main
from tests.conftest import make_episode

DATASETS = ("inbc", "loc", "det", "spa", "temp")


def _warehouse(root: Path, datasets: tuple[str, ...]) -> Path:
    for seed in (0, 1):
        for name, rows in episode_rows(make_episode(seed), f"ep{seed}", f"ep{seed}.mcap").items():
            write_rows(Warehouse.at(root), name, rows, f"p{seed}")
        for dataset in datasets:
            generate_unit(dataset, Warehouse.at(root), {f"p{seed}": ""}, 0, "run", None)
    publish_views(Warehouse.at(root))
    return root


@pytest.fixture(scope="module")
def warehouse(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return _warehouse(tmp_path_factory.mktemp("report") / "wh", DATASETS)


@pytest.fixture(scope="module")
def page(warehouse: Path) -> str:
    return render_html(Warehouse.at(warehouse))


class _Page(HTMLParser):
    """Every tag with its attributes, and the text of each script by its id."""

    def __init__(self) -> None:
        super().__init__()
        self.tags: list[tuple[str, dict[str, str | None]]] = []
        self.scripts: list[tuple[str | None, str]] = []
        self._script: str | None | bool = False

    def handle_starttag(self, tag: str, attrs: list[tuple[str, str | None]]) -> None:
        self.tags.append((tag, dict(attrs)))
        if tag == "script":
            self._script = dict(attrs).get("id")
            self.scripts.append((self._script, ""))

    def handle_endtag(self, tag: str) -> None:
        if tag == "script":
            self._script = False

    def handle_data(self, data: str) -> None:
        if self._script is not False:
            name, text = self.scripts[-1]
            self.scripts[-1] = (name, text + data)


def _parsed(page: str) -> _Page:
    parser = _Page()
    parser.feed(page)
    return parser


def _figure(page: str, key: str) -> tuple[list[dict], dict]:
    """The data and layout a chart's `Plotly.newPlot` call carries, decoded from the page."""
    match = re.search(r'Plotly\.newPlot\(\s*"chart-' + re.escape(key) + r'",\s*', page)
    assert match, f"no chart {key}"
    decoder = json.JSONDecoder()
    data, end = decoder.raw_decode(page, match.end())
    layout, _ = decoder.raw_decode(page, page.index("{", end))
    return data, layout


def _one(warehouse: Path, sql: str) -> int:
    return query(Warehouse.at(warehouse), sql)[1][0][0]


def test_every_chart_is_on_the_page_with_its_data(page: str) -> None:
    sections = re.findall(r'<section id="([a-z_]+)" data-chart="\1">', page)
    assert sections == [chart.key for chart in CHARTS]
    for chart in CHARTS:
        data, layout = _figure(page, chart.key)
        assert data and all(trace.get("x") is not None or trace.get("z") is not None for trace in data), chart.key
        assert chart.title in page


def test_the_numbers_are_the_warehouse_numbers(page: str, warehouse: Path) -> None:
    data, _ = _figure(page, "samples")
    assert sum(sum(t["y"]) for t in data) == _one(warehouse, "SELECT count(*) FROM conversations")
    assert {t["name"] for t in data} == {"visual_manipulation"}
    lengths, _ = _figure(page, "answer_lengths")
    per_dataset = {t["name"]: sum(t["y"]) for t in lengths}
    assert per_dataset == dict(query(Warehouse.at(warehouse), "SELECT dataset, count(*) FROM conversations GROUP BY 1")[1])
    shapes, _ = _figure(page, "shapes")
    assert sum(sum(t["y"]) for t in shapes) == _one(warehouse, "SELECT count(*) FROM objects")
    boxes, _ = _figure(page, "box_sizes")
    assert sum(c[2] for c in boxes[0]["customdata"]) == _one(warehouse, "SELECT count(*) FROM boxes WHERE view = 'front'")
    templates, _ = _figure(page, "templates")
    cells = sum(v for row in templates[0]["z"] for v in row if v is not None)
    assert cells == _one(warehouse, "SELECT count(*) FROM conversations WHERE template_id IS NOT NULL")


def test_relation_words_are_counted_from_the_answers(page: str, warehouse: Path) -> None:
    answers = [r[0] for r in query(Warehouse.at(warehouse), "SELECT gpt FROM conversations WHERE dataset = 'spa'")[1]]
    expected = Counter(re.findall(r" is (left|right|horizontally containing) and ", " ".join(answers)))
    expected += Counter(re.findall(r" and (top|bottom|vertically containing) from ", " ".join(answers)))
    data, _ = _figure(page, "spatial_words")
    got = Counter({x: y for t in data for x, y in zip(t["x"], t["y"], strict=True) if y})
    assert got == expected and sum(got.values()) == 2 * len(answers)
    temporal, _ = _figure(page, "temporal_words")
    n_temp = _one(warehouse, "SELECT count(*) FROM conversations WHERE dataset = 'temp'")
    assert sum(temporal[0]["y"]) == n_temp > 0


def test_nothing_is_fetched_from_outside_the_file(page: str) -> None:
    parsed = _parsed(page)
    for tag, attrs in parsed.tags:
        assert tag not in {"link", "img", "iframe", "object", "embed", "base"}, tag
        assert "src" not in attrs, (tag, attrs)
        href = attrs.get("href")
        assert href is None or href.startswith("#"), (tag, href)
    library = [text for name, text in parsed.scripts if name == PLOTLY_SCRIPT_ID]
    assert len(library) == 1 and "Plotly" in library[0] and len(library[0]) > 1_000_000  # inlined, not linked
    ours = page.replace(library[0], "")
    assert not re.search(r"(https?:)?//[a-z0-9.-]+\.[a-z]{2,}", ours, re.IGNORECASE), "a URL outside the Plotly library"
    assert "@import" not in ours and "url(" not in ours


def test_a_chart_without_data_says_so(tmp_path: Path) -> None:
    page = render_html(Warehouse.at(_warehouse(tmp_path / "wh", ("loc",))))
    for key in ("spatial_words", "temporal_words"):
        section = page[page.index(f'<section id="{key}"') :]
        assert section[: section.index("</section>")].count("No data for this chart") == 1
    assert _figure(page, "samples")[0]  # the charts with data are still drawn


def test_cli_writes_the_page(warehouse: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "report.html"
    assert main(["report", "--html", str(out), "--warehouse", str(warehouse)]) == 0
    assert "self-contained" in capsys.readouterr().out
    assert out.read_text(encoding="utf-8").startswith("<!DOCTYPE html>")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report.html"]
    with pytest.raises(SystemExit) as exc:
        main(["report", "--html", str(tmp_path / "missing" / "r.html"), "--warehouse", str(warehouse)])
    assert exc.value.code == 2 and "existing directory" in capsys.readouterr().err
