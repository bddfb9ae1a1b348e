"""The path a newcomer walks: each stage alone over what a warehouse holds, imports whose
inputs are unusable, and a warehouse that moves. (The first run on a new machine, from an
installed wheel under a new HOME, is `test_packaging.py`'s.)"""

from __future__ import annotations

import json
import os
import pty
import shutil
import subprocess
import sys
from pathlib import Path

import duckdb
import pytest
from conftest import shared_path

from llara_data.config import DEFAULT_DATASETS, RunConfig
from llara_data.text.templates import DEFAULT_DIR
from llara_data.warehouse.layout import Warehouse
from llara_data.warehouse.parquet import read_table
from llara_data_flows.pipeline import run_pipeline

pytestmark = pytest.mark.usefixtures("prefect_server")  # end to end: commands run flows

CLI = Path(sys.executable).with_name("llara-data")
COUNT_BY_DATASET = "SELECT dataset, count(*) AS n FROM conversations GROUP BY 1 ORDER BY 1"


def llara(*args: str, cwd: Path, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [CLI, *args], capture_output=True, text=True, cwd=cwd, env=env or os.environ.copy(), timeout=600
    )


def assert_clean(result: subprocess.CompletedProcess[str]) -> None:
    """No traceback and no Prefect log line reached the console."""
    output = result.stdout + result.stderr
    assert "Traceback" not in output and "ERROR" not in output and "| INFO" not in output, output


@pytest.fixture(scope="module")
def sim_warehouse(harness, tmp_path_factory) -> Path:
    """One simulated episode with two datasets: MCAP files to import elsewhere."""
    warehouse = tmp_path_factory.mktemp("sim") / "wh"
    run_pipeline(RunConfig(episodes_per_task=2, datasets=("inbc", "loc"), audit_episodes=0, warehouse=str(warehouse), workers=1))
    return warehouse


def test_an_import_with_no_usable_input_says_so_in_one_line_and_commits_its_rejects(tmp_path: Path) -> None:
    bad = tmp_path / "garbage.mcap"
    bad.write_bytes(b"not an mcap file at all")
    warehouse = tmp_path / "wh"
    result = llara("import", "mcap", str(bad), "--warehouse", str(warehouse), cwd=tmp_path)
    assert result.returncode == 1, result.stdout + result.stderr
    assert_clean(result)
    assert result.stdout.startswith("llara-data import mcap ") and ": 1 input\n" in result.stdout
    lines = result.stderr.strip().splitlines()
    assert lines == ['llara-data: 0 of 1 inputs usable; 1 rejected: see `llara-data sql "SELECT * FROM rejects"`']
    rejects = read_table(Warehouse.at(warehouse), "rejects").to_pylist()
    assert [(r["source_path"], r["stage"]) for r in rejects] == [(str(bad), "import")]
    assert "not an MCAP file" in rejects[0]["reason"]
    runs = read_table(Warehouse.at(warehouse), "runs").to_pylist()
    assert [r["status"] for r in runs] == ["rejected"]


def test_an_import_of_one_good_and_two_bad_inputs_commits_the_good_one(sim_warehouse: Path, tmp_path: Path) -> None:
    good = sorted((sim_warehouse / "mcap").rglob("*.mcap"))[0]
    inputs = tmp_path / "in"
    inputs.mkdir()
    shutil.copy(good, inputs / "good.mcap")
    (inputs / "garbage.mcap").write_bytes(b"\x89MCAP0\r\n but nothing after")
    (inputs / "truncated.mcap").write_bytes(good.read_bytes()[:2000])
    warehouse = tmp_path / "wh"
    result = llara("import", "mcap", str(inputs), "--warehouse", str(warehouse), "--audit", "1", cwd=tmp_path)
    assert result.returncode == 0, result.stdout + result.stderr
    assert_clean(result)
    assert "Inputs:    3 given, 1 usable" in result.stdout
    episodes = read_table(Warehouse.at(warehouse), "episodes").to_pylist()
    assert len(episodes) == 1 and episodes[0]["mcap_path"].startswith("mcap/")
    rejected = sorted(Path(r["source_path"]).name for r in read_table(Warehouse.at(warehouse), "rejects").to_pylist())
    assert rejected == ["garbage.mcap", "truncated.mcap"]
    assert read_table(Warehouse.at(warehouse), "conversations").num_rows > 0

    again = llara("import", "mcap", str(inputs), "--warehouse", str(warehouse), "--audit", "0", cwd=tmp_path)
    assert again.returncode == 0 and "nothing changed" in again.stdout, again.stdout + again.stderr
    assert len(read_table(Warehouse.at(warehouse), "rejects")) == 2, "a re-run of the same input adds no rejects"


def test_annotate_and_generate_redo_an_imported_warehouse_only_where_something_changed(harness, tmp_path: Path) -> None:
    sample = shared_path("vima-sample")
    warehouse = tmp_path / "wh"
    inputs = tuple(str(p) for p in sorted(sample.iterdir()) if p.name in ("rotate", "visual_manipulation"))
    base = {"warehouse": str(warehouse), "audit_episodes": 0, "workers": 1}
    run_pipeline(RunConfig(source="vima", inputs=inputs, **base))
    before = {name: read_table(Warehouse.at(warehouse), name) for name in ("boxes", "conversations", "mixtures")}

    annotated = run_pipeline(RunConfig(source="warehouse", stage="annotate", datasets=(), **base))
    assert annotated.work() == {"simulated": 0, "annotated": 0, "generated": 0, "mixed": 0, "skipped": 1}
    generated = run_pipeline(RunConfig(source="warehouse", stage="generate", **base))
    assert (generated.generated, generated.mixed) == (0, 0) and generated.skipped == len(DEFAULT_DATASETS) + 1
    assert generated.episodes == annotated.episodes > 0
    assert all(read_table(Warehouse.at(warehouse), name).equals(table) for name, table in before.items())

    pools = tmp_path / "pools"
    pools.mkdir()
    loc = json.loads((DEFAULT_DIR / "loc.json").read_text())
    loc["templates"] = [f"Reworded: {t}" for t in loc["templates"]]
    (pools / "loc.json").write_text(json.dumps(loc))
    reworded = run_pipeline(RunConfig(source="warehouse", stage="generate", templates_dir=str(pools), **base))
    assert reworded.generated == 1 and reworded.mixed == 1  # only loc uses the changed pool
    rows = read_table(Warehouse.at(warehouse), "conversations").to_pylist()
    assert all(r["human"].startswith("<image>\nReworded: ") for r in rows if r["dataset"] == "loc")
    untouched = [r for r in before["conversations"].to_pylist() if r["dataset"] != "loc"]
    assert [r for r in rows if r["dataset"] != "loc"] == untouched


def test_generate_on_an_empty_warehouse_is_one_line(tmp_path: Path) -> None:
    result = llara("generate", "--warehouse", str(tmp_path / "nothing"), cwd=tmp_path)
    assert result.returncode == 2 and len(result.stderr.strip().splitlines()) == 1, result.stderr
    assert "no annotated episodes" in result.stderr and not (tmp_path / "nothing").exists()


def test_a_copied_warehouse_answers_the_same_sql_through_the_cli_and_duckdb(sim_warehouse: Path, tmp_path: Path) -> None:
    original = tmp_path / "original"
    shutil.copytree(sim_warehouse, original)
    expected = llara("sql", COUNT_BY_DATASET, "--format", "csv", "--warehouse", str(original), cwd=tmp_path).stdout
    copy = tmp_path / "elsewhere" / "copy"
    shutil.copytree(original, copy)
    shutil.rmtree(original)

    answer = llara("sql", COUNT_BY_DATASET, "--format", "csv", "--warehouse", str(copy), cwd=tmp_path)
    assert answer.returncode == 0, answer.stderr
    assert answer.stdout == expected and expected.startswith("dataset,n\ninbc,")

    other_directory = tmp_path / "elsewhere"  # a plain DuckDB client, after llara-data touched the copy
    database = str(copy / "llara.duckdb")
    script = f"import duckdb; print(duckdb.connect({database!r}, read_only=True).sql({COUNT_BY_DATASET!r}).fetchall())"
    plain = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, cwd=other_directory)
    assert plain.returncode == 0, plain.stderr
    rows = [line.split(",") for line in expected.strip().splitlines()[1:]]
    assert plain.stdout.strip() == str([(name, int(n)) for name, n in rows])
    roots = duckdb.connect(str(copy / "llara.duckdb"), read_only=True).sql("SELECT root FROM warehouse_info").fetchall()
    assert roots == [(str(copy),)]


def test_a_first_run_in_a_terminal_prints_our_lines_only(tmp_path: Path) -> None:
    """In a terminal, Prefect greets a user it has not met with a notice about the usage data
    it then sends; the command turns that off (a user's own DO_NOT_TRACK would win). Outside
    CI, as Prefect stays quiet in CI by itself, and under a Prefect home that has never run a
    flow in a terminal."""
    from prefect._internal.analytics.ci_detection import CI_ENV_VARS

    env = {k: v for k, v in os.environ.items() if k not in CI_ENV_VARS and k != "DO_NOT_TRACK"}
    home = Path(env["PREFECT_HOME"])
    leader, follower = pty.openpty()
    command = [CLI, "run", "--episodes-per-task", "1", "--datasets", "inbc", "--audit", "0", "--warehouse", str(tmp_path / "wh")]
    with subprocess.Popen(command, stdin=follower, stdout=follower, stderr=follower, env=env, cwd=tmp_path) as process:
        os.close(follower)
        output = b""
        while True:
            try:
                data = os.read(leader, 4096)
            except OSError:  # the terminal's other side closed: the command is done
                break
            if not data:
                break
            output += data
        process.wait(timeout=300)
    os.close(leader)
    text = output.decode(errors="replace")
    assert process.returncode == 0, text
    assert text.startswith("llara-data run "), text
    assert "usage data" not in text and "telemetry" not in text.lower(), text
    assert not (home / ".sdk_telemetry" / "notice_shown").exists()
