"""The package as a plain `pip install .` gives it: a wheel with its data files inside, no
generic top-level names, running from any directory."""

from __future__ import annotations

import os
import subprocess
import sys
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_of_the_tree_is_in_the_wheel_list() -> None:
    listed = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]["packages"])
    found = {".".join(p.parent.relative_to(ROOT).parts) for p in (ROOT / "llara_data").rglob("__init__.py")}
    found |= {"llara_data_flows"} if (ROOT / "flows" / "__init__.py").is_file() else set()
    found |= {"llara_data_cli"} if (ROOT / "cli" / "__init__.py").is_file() else set()
    assert listed == found


def test_the_installed_wheel_runs_from_an_empty_directory_on_a_new_machine(tmp_path: Path) -> None:
    """Build the wheel, install it with its dependencies (the pinned versions) into a new
    virtual environment that sees nothing of the test environment, and run a one-episode
    pipeline from an empty directory under a new HOME with no Prefect settings: Prefect's
    first start creates and migrates its database, which takes longer than Prefect's own
    start-up timeout allows on two cores. This pip installs into the new environment
    (`--python`, so the environment needs no pip of its own) and skips byte-compiling
    (Python compiles what it imports): the same files installed, in less time."""
    pip = [sys.executable, "-m", "pip"]
    built = subprocess.run(
        [*pip, "wheel", "--no-deps", "--no-build-isolation", "-q", "-w", str(tmp_path / "dist"), str(ROOT)],
        capture_output=True, text=True,
    )  # fmt: skip
    assert built.returncode == 0, built.stderr
    wheel = next((tmp_path / "dist").glob("llara_data-*.whl"))
    venv = tmp_path / "venv"
    subprocess.run([sys.executable, "-m", "venv", "--without-pip", str(venv)], check=True)
    installed = subprocess.run(
        [*pip, "--python", venv / "bin" / "python", "install", "-q", "--no-compile", "-c", str(ROOT / "constraints.txt"), wheel],
        capture_output=True, text=True,
    )  # fmt: skip
    assert installed.returncode == 0, installed.stderr[-3000:]
    site = next((venv / "lib").glob("python3*/site-packages"))
    ours = {p.name for p in site.iterdir() if p.name.startswith(("llara", "flows", "schemas"))}
    assert {"llara_data", "llara_data_cli", "llara_data_flows"} <= ours and not ours & {"cli", "flows", "schemas"}
    assert (site / "llara_data" / "schemas" / "templates" / "loc.json").is_file()

    empty = tmp_path / "empty"
    empty.mkdir()
    home = tmp_path / "home"
    home.mkdir()
    env = {k: v for k, v in os.environ.items() if not k.startswith(("PREFECT_", "PYTHON", "VIRTUAL_ENV"))}
    env["HOME"] = str(home)
    run = subprocess.run(
        [venv / "bin" / "llara-data", "run", "--episodes-per-task", "1", "--audit", "1"],
        capture_output=True, text=True, cwd=empty, env=env, timeout=600,
    )  # fmt: skip
    assert run.returncode == 0, run.stdout + run.stderr
    output = run.stdout + run.stderr
    assert "Traceback" not in output and "ERROR" not in output and "template pool not found" not in output
    assert "first start on this machine" in run.stdout and (home / ".prefect" / "prefect.db").is_file()
    assert (empty / "warehouse" / "data" / "llara.duckdb").is_file()
