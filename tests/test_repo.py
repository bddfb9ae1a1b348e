"""The repository's promises to a new user: the README's commands are the real ones, and CI
runs exactly the README's test command."""

from __future__ import annotations

import argparse
import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_ci_runs_the_readme_test_command() -> None:
    readme = (ROOT / "README.md").read_text()
    command = (ROOT / ".ci" / "run").read_text().strip().splitlines()[-1]
    assert command.endswith(".venv/bin/python -m pytest")
    assert f"```bash\n{command}\n```" in readme


def _section(readme: str, heading: str) -> str:
    start = readme.index(f"\n{heading}\n")
    end = readme.find("\n## ", start + len(heading) + 2)
    return readme[start : end if end != -1 else len(readme)]


def test_readme_set_up_command_installs_the_pinned_project_and_runs_its_command() -> None:
    """The README's first command, read from the README: it makes the venv, installs this
    project with the pins CI uses, and runs the console script the project declares."""
    readme = (ROOT / "README.md").read_text()
    block = _section(readme, "## Set up and run").split("```bash\n", 1)[1].split("\n```", 1)[0]
    make_venv, install, run = block.strip().split(" && ")
    assert make_venv == "python3 -m venv .venv"
    pip, *args = install.split()
    assert pip == ".venv/bin/pip" and args[:2] == ["install", "-q"]
    assert args[args.index("-c") + 1] == "constraints.txt" and (ROOT / "constraints.txt").is_file()
    assert args[-2:] == ["-e", "."]  # the project itself, no extras: what a user needs
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    program, command = run.split()
    assert program.removeprefix(".venv/bin/") in scripts and command == "run"


def _documented_commands(readme: str) -> dict[str, set[str]]:
    """The `## Commands` block: each `llara-data <command>` with the flags its lines name."""
    block = _section(readme, "## Commands").split("```\n", 1)[1].split("\n```", 1)[0]
    flags: dict[str, set[str]] = {}
    command = ""
    for line in block.splitlines():
        if line.startswith("llara-data "):
            command = line.split()[1]
        flags.setdefault(command, set()).update(re.findall(r"(?<![\w-])--[a-z][a-z-]*", line))
    return flags


def test_readme_documents_every_command_and_only_flags_it_has() -> None:
    """Every subcommand of the real parser is in the README's command list, with no
    command or flag the parser does not have."""
    from llara_data_cli import build_parser

    parser = build_parser()
    (sub,) = [action for action in parser._actions if isinstance(action, argparse._SubParsersAction)]
    documented = _documented_commands((ROOT / "README.md").read_text())
    assert set(documented) == set(sub.choices)
    for command, flags in documented.items():
        subparser = sub.choices[command]
        nested = [a for a in subparser._actions if isinstance(a, argparse._SubParsersAction)]
        parsers = [subparser, *(p for a in nested for p in a.choices.values())]  # import vima|coco|mcap
        known = {option for p in parsers for action in p._actions for option in action.option_strings}
        assert flags <= known, f"llara-data {command}: the README names {sorted(flags - known)}, which it lacks"
