"""Issue 20: what a hostile but realistic user found (permissions, exports, rejects,
settings, imports, checks); each test failed before its fix."""

from __future__ import annotations

import os
import stat
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import pytest

from llara_data.annotate.rows import episode_rows
from llara_data.record.mcap_writer import write_episode
from llara_data.warehouse.attempt import Attempt
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.manifest import MANIFEST
from llara_data.warehouse.parquet import write_rows
from llara_data.warehouse.views import DATABASE_NAME, publish_views
from tests.conftest import annotate_files, make_episode

ATTEMPT = "20990101T000000000000x1"


@contextmanager
def umask(mask: int) -> Iterator[None]:
    old = os.umask(mask)
    try:
        yield
    finally:
        os.umask(old)


def _mode(path: Path) -> int:
    return stat.S_IMODE(path.stat().st_mode)


@pytest.mark.parametrize("mask, expected", [(0o022, 0o644), (0o027, 0o640)])
def test_warehouse_files_honour_the_umask(tmp_path: Path, mask: int, expected: int) -> None:
    root = tmp_path / "wh"
    with umask(mask):
        rows = episode_rows(make_episode(0), "ep0", "mcap/ep0.mcap")
        attempt = Attempt(Warehouse.at(root), ATTEMPT)
        written = [Path(p) for name, table in rows.items() for p in write_rows(attempt, name, table, "p0")]
        attempt.commit()
        publish_views(Warehouse.at(root))
        mcap = Path(write_episode(make_episode(0), root / "mcap" / "ep0.mcap"))
    files = [root / MANIFEST, root / DATABASE_NAME, mcap, *(root / p.relative_to(root) for p in written)]
    assert written and all(f.is_file() for f in files)
    assert {f.name: oct(_mode(f)) for f in files} == {f.name: oct(expected) for f in files}


def _coco_with_rejects(folder: Path, missing: list[str]) -> Path:
    """One good image, plus an entry per name in `missing` whose file does not exist."""
    import json

    import numpy as np
    from PIL import Image

    (folder / "img").mkdir(parents=True)
    Image.fromarray(np.full((32, 32, 3), 200, np.uint8)).save(folder / "img" / "a.png")
    images = [{"id": 1, "file_name": "a.png", "width": 32, "height": 32}]
    images += [{"id": 2 + i, "file_name": name, "width": 32, "height": 32} for i, name in enumerate(missing)]
    annotations = [{"id": 1, "image_id": 1, "category_id": 1, "bbox": [2, 2, 10, 10], "area": 100, "iscrowd": 0}]
    path = folder / "boxes.json"
    path.write_text(json.dumps({"images": images, "annotations": annotations, "categories": [{"id": 1, "name": "duck"}]}))
    return path


def _import_rejects(warehouse: Path, annotations: Path, attempt: str, seed: int = 0) -> str:
    """The import's library steps as the flow runs them: plan, import, write rejects, commit."""
    from llara_data.config import RunConfig
    from llara_data.stages.imports import import_unit, plan_imports, write_import_rejects

    images = str(annotations.parent / "img")
    config = RunConfig(source="coco", inputs=(str(annotations),), images=images, tasks=(), seed=seed)
    units, rejects = plan_imports(config)
    for unit in units:
        rejects += import_unit(unit, Warehouse.at(warehouse), config.run_id).rejects
    into = Attempt(Warehouse.at(warehouse), attempt)
    write_import_rejects(into, config, rejects)
    into.commit()
    return config.run_id


def test_rejects_accumulate_across_imports_and_a_rerun_does_not_duplicate(tmp_path: Path) -> None:
    from llara_data.warehouse.parquet import read_table

    warehouse = tmp_path / "wh"
    first = _coco_with_rejects(tmp_path / "first", ["gone1.png", "gone2.png"])
    second = _coco_with_rejects(tmp_path / "second", ["gone3.png"])
    run_a = _import_rejects(warehouse, first, "20990101T000000000001x1")
    run_b = _import_rejects(warehouse, second, "20990101T000000000002x1")
    rows = read_table(Warehouse.at(warehouse), "rejects").to_pylist()
    assert sorted((Path(r["source_path"]).name, r["run_id"]) for r in rows) == [
        ("gone1.png", run_a),
        ("gone2.png", run_a),
        ("gone3.png", run_b),
    ]
    assert all(r["reason"] for r in rows)
    again = _import_rejects(warehouse, first, "20990101T000000000003x1", seed=1)  # same inputs, another run id
    assert again != run_a
    rejects = read_table(Warehouse.at(warehouse), "rejects").to_pylist()
    assert sorted((Path(r["source_path"]).name, r["run_id"]) for r in rejects) == [
        ("gone1.png", again),
        ("gone2.png", again),
        ("gone3.png", run_b),
    ]


@pytest.fixture
def exported_warehouse(tmp_path: Path) -> Path:
    """A warehouse with loc samples, as tests/test_export.py builds one."""
    from llara_data.stages.generate import generate_unit

    wh = tmp_path / "wh"
    for name, rows in episode_rows(make_episode(0), "ep0", "ep0.mcap").items():
        write_rows(Warehouse.at(wh), name, rows, "p0")
    generate_unit("loc", Warehouse.at(wh), {"p0": ""}, 0, "run", None)
    publish_views(Warehouse.at(wh))
    return wh


def _tree(root: Path) -> dict[str, bytes]:
    return {str(p.relative_to(root)): p.read_bytes() for p in sorted(root.rglob("*")) if p.is_file()}


def test_an_export_never_replaces_the_warehouse_or_a_foreign_folder(exported_warehouse: Path, tmp_path: Path) -> None:
    from llara_data.export.llava import MARKER, ExportError, export_llava

    wh = exported_warehouse
    before = _tree(wh)
    foreign = tmp_path / "thesis"
    foreign.mkdir()
    (foreign / "chapter1.tex").write_text("years of work")
    for out, message in [
        (wh, "would overwrite the warehouse"),
        (wh / "conversations", "would overwrite the warehouse"),
        (wh / "new-inside", "would overwrite the warehouse"),
        (tmp_path, "would overwrite the warehouse"),  # holds the warehouse
        (foreign, "holds no earlier export"),
        (foreign / "chapter1.tex", "not a folder"),
    ]:
        with pytest.raises(ExportError, match=message):
            export_llava(Warehouse.at(wh), "loc", out, overwrite=True)
    assert _tree(wh) == before and (foreign / "chapter1.tex").read_text() == "years of work"
    out = tmp_path / "export"
    first = export_llava(Warehouse.at(wh), "loc", out)
    assert (out / MARKER).is_file()
    assert export_llava(Warehouse.at(wh), "loc", out, overwrite=True).samples == first.samples  # an earlier export may go
    empty = tmp_path / "empty"
    empty.mkdir()
    assert export_llava(Warehouse.at(wh), "loc", empty).samples == first.samples


def test_the_console_refuses_to_export_over_the_warehouse(exported_warehouse: Path, tmp_path: Path) -> None:
    import subprocess
    import sys

    wh = exported_warehouse
    before = _tree(wh)
    cli = Path(sys.executable).with_name("llara-data")
    args = ["export", "llava", "--dataset", "loc", "--out", str(wh), "--overwrite", "--warehouse", str(wh)]
    result = subprocess.run([cli, *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "warehouse" in result.stderr and "Traceback" not in result.stderr
    assert _tree(wh) == before


def _validated(**settings: object):
    from llara_data.config import RunConfig, validate
    from llara_data.datasets.registry import GENERATORS
    from llara_data.tasks import TASKS

    return validate(RunConfig.from_settings(settings), {name: cls.levels for name, cls in TASKS.items()}, sorted(GENERATORS))


def _toml(tmp_path: Path, text: str) -> dict[str, object]:
    from llara_data.config import load_file

    path = tmp_path / "settings.toml"
    path.write_text(text)
    return load_file(path)


def test_settings_are_typed_and_lists_are_lists(tmp_path: Path) -> None:
    from llara_data.config import ConfigError

    assert _validated(**_toml(tmp_path, 'tasks = "visual_manipulation"')).tasks == ("visual_manipulation",)
    assert _validated(**_toml(tmp_path, 'tasks = "rotate, visual_manipulation"')).tasks == ("rotate", "visual_manipulation")
    assert _validated(tasks=("rotate", "rotate"), datasets=("loc", "loc", "det")).tasks == ("rotate",)
    assert _validated(datasets=("loc", "loc", "det")).datasets == ("loc", "det")
    for text, message in [
        ("warehouse = 5", "warehouse must be a string, got 5"),
        ("seed = true", "seed must be an integer, got True"),
        ("episodes_per_task = 2.5", "episodes-per-task must be an integer"),
        ("tasks = 3", "tasks must be a list of strings"),
        ("datasets = [1, 2]", "datasets must be a list of strings"),
        ('templates_dir = "/nonexistent/pools"', "templates folder /nonexistent/pools does not exist"),
    ]:
        with pytest.raises(ConfigError, match=message) as refused:
            _validated(**_toml(tmp_path, text))
        assert "\n" not in str(refused.value)


def test_workers_are_capped_at_a_few_per_core_with_a_notice() -> None:
    from llara_data.config import CORES, MAX_WORKERS, workers_notice

    config = _validated(workers=1000)
    assert MAX_WORKERS == 4 * CORES and config.workers == MAX_WORKERS
    notice = workers_notice(1000, config)
    assert notice is not None and "--workers 1000 capped at" in notice and "\n" not in notice
    assert workers_notice(1, _validated(workers=1)) is None


@pytest.mark.parametrize(
    "args, toml, message",
    [
        (["--templates", "/nonexistent"], None, "templates folder /nonexistent does not exist"),
        ([], "warehouse = 5", "warehouse must be a string"),
        ([], "seed = true", "seed must be an integer"),
    ],
)
def test_the_console_refuses_bad_settings_in_one_line(tmp_path: Path, args: list[str], toml: str | None, message: str) -> None:
    import subprocess
    import sys

    if toml is not None:
        (tmp_path / "c.toml").write_text(toml + "\n")
        args = [*args, "--config", str(tmp_path / "c.toml")]
    cli = Path(sys.executable).with_name("llara-data")
    result = subprocess.run([cli, "run", *args], capture_output=True, text=True, cwd=tmp_path, timeout=120)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert message in result.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == (["c.toml"] if toml else [])  # no ./5, no warehouse


def _zip_episode(archive: Path, episode: Path, names: list[str]) -> Path:
    """Zip `episode`'s files under each of `names` exactly as written (no clean-up by zipfile)."""
    import zipfile

    with zipfile.ZipFile(archive, "w") as out:
        for name in names:
            for file in sorted(p for p in episode.rglob("*") if p.is_file()):
                out.writestr(zipfile.ZipInfo(f"{name}/{file.relative_to(episode).as_posix()}"), file.read_bytes())
    return archive


def test_zip_entry_names_are_normalised_and_unknown_tasks_rejected(tmp_path: Path) -> None:
    from llara_data.importers import find_vima_episodes
    from llara_data.importers.vima import VIMA_TASKS
    from llara_data.tasks import TASKS
    from tests.synthetic_episodes import write_synthetic_episode

    assert set(VIMA_TASKS) <= set(TASKS)
    episode = write_synthetic_episode(tmp_path / "src" / "rotate" / "000000", seed=1, n_steps=1)
    archive = _zip_episode(
        tmp_path / "evil.zip",
        episode,
        ["../../evil_task/000000", "vima_v6/rotate/../evil_task/000001", "vima_v6/./rotate//000002", "/abs/rotate/000003"],
    )
    sources, rejects = find_vima_episodes([archive])
    assert [(s.task, s.source_path.removeprefix(f"{archive}/")) for s in sources] == [("rotate", "vima_v6/rotate/000002")]
    reasons = {r.source_path.removeprefix(f"{archive}/"): r.reason for r in rejects}
    assert set(reasons) == {"../../evil_task/000000", "/abs/rotate/000003", "vima_v6/evil_task/000001"}
    assert "outside the archive" in reasons["../../evil_task/000000"]
    assert "outside the archive" in reasons["/abs/rotate/000003"]
    assert reasons["vima_v6/evil_task/000001"].startswith("unknown task 'evil_task'")
    assert not [s for s in sources if s.task not in VIMA_TASKS]


def test_a_folder_of_an_unknown_task_is_rejected_with_a_reason(tmp_path: Path) -> None:
    from llara_data.importers import find_vima_episodes
    from tests.synthetic_episodes import write_synthetic_episode

    write_synthetic_episode(tmp_path / "vima" / "evil_task" / "000000", seed=1, n_steps=1)
    write_synthetic_episode(tmp_path / "vima" / "rotate" / "000000", seed=2, n_steps=1)
    sources, rejects = find_vima_episodes([tmp_path / "vima"])
    assert [s.task for s in sources] == ["rotate"]
    assert [(Path(r.source_path).parent.name, r.reason.split(" (")[0]) for r in rejects] == [
        ("evil_task", "unknown task 'evil_task'")
    ]


def test_check_covers_the_coco_action_datasets(tmp_path: Path) -> None:
    import json

    import numpy as np
    from PIL import Image

    from llara_data.datasets.check import check_rows, check_warehouse
    from llara_data.datasets.inputs import load_episodes
    from llara_data.importers import import_coco
    from llara_data.stages.generate import generate_unit

    (tmp_path / "img").mkdir()
    for name in ("a.png", "b.png"):
        Image.fromarray(np.random.default_rng(len(name)).integers(0, 255, (120, 160, 3), dtype=np.uint8)).save(
            tmp_path / "img" / name
        )
    boxes = [(1, 1, [10, 10, 30, 20]), (1, 2, [60, 40, 40, 50]), (1, 3, [110, 70, 30, 30]), (2, 1, [20, 20, 50, 50])]
    coco = {
        "images": [{"id": 1, "file_name": "a.png"}, {"id": 2, "file_name": "b.png"}],
        "annotations": [
            {"id": i, "image_id": image, "category_id": c, "bbox": bbox, "area": bbox[2] * bbox[3], "iscrowd": 0}
            for i, (image, c, bbox) in enumerate(boxes, start=1)
        ],
        "categories": [{"id": 1, "name": "duck"}, {"id": 2, "name": "cupcake"}, {"id": 3, "name": "green pepper"}],
    }
    (tmp_path / "boxes.json").write_text(json.dumps(coco))
    warehouse = tmp_path / "wh"
    summary = import_coco(tmp_path / "boxes.json", tmp_path / "img", Warehouse.at(warehouse), "run")
    attempt = Attempt(Warehouse.at(warehouse), ATTEMPT)
    annotate_files(summary.mcap_paths, attempt, "p0", "run")
    made = {name: generate_unit(name, attempt, {"p0": ""}, 0, "run")[0] for name in ("coco_rotation", "coco_put_on_top")}
    assert made == {"coco_rotation": 2, "coco_put_on_top": 1}
    assert check_warehouse(attempt) == []

    from llara_data.warehouse.parquet import read_table

    rows = read_table(attempt, "conversations").to_pylist()
    episodes = load_episodes(attempt, "p0")
    (on_top,) = [r for r in rows if r["dataset"] == "coco_put_on_top"]
    rotation = next(r for r in rows if r["dataset"] == "coco_rotation")
    tampered = [
        {**on_top, "gpt": on_top["gpt"].replace("<r>[0]</r>", "<r>[90]</r>")},
        {**rotation, "gpt": rotation["gpt"].replace("Pick up the <p>", "Pick up the <p>big ")},
    ]
    problems = [m.problem for m in check_rows(tampered, episodes)]
    assert len(problems) == 2 and "putting on top rotates 0" in problems[0] and "no box of 'big" in problems[1]
