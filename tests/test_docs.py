"""The documents say what the code does, where a test can read it: README.md is a guide of at most 300 lines whose
set-up commands are the ones CI runs and whose command table names every command; docs/DESIGN.md's command table
names every command and its schema history reaches the version the code writes; docs/METHOD.md and
docs/MEASUREMENTS.md exist and the README points to them."""
from __future__ import annotations

import argparse
import re
from pathlib import Path

from tests.test_architecture import design_table

REPO = Path(__file__).resolve().parents[1]
README = REPO / "README.md"
#: The longest the user's guide may be (issue 34: the method and the measurements have their own documents).
MAX_README_LINES = 300
#: The first screen: the question, the figure and the two set-up commands are within it.
FIRST_SCREEN_LINES = 40
#: The set-up commands, exactly (the main job; the tests), and the full command CI (.ci/run) runs.
MAIN_JOB = "python3 -m venv .venv && .venv/bin/pip install -e . && .venv/bin/shadebench run --quick --out out"
TESTS = "python3 -m venv .venv && .venv/bin/pip install -e '.[test]' && .venv/bin/python -m pytest"
FULL = '.venv/bin/python -m pytest -m "slow or not slow" --durations=15'


def commands() -> set[str]:
    """The subcommands `shadebench` has: every `add_parser("NAME"` of bench/cli/ (read from the source: building
    the parser imports GL and the rest, seconds a test)."""
    found = {name for path in (REPO / "bench" / "cli").glob("*.py")
             for name in re.findall(r"""\.add_parser\(\s*["'](\w+)["']""", path.read_text())}
    return found


def test_the_commands_are_read_as_the_parser_has_them():
    from bench.cli import build_parser
    sub = next(a for a in build_parser()._actions if isinstance(a, argparse._SubParsersAction))
    assert commands() == set(sub.choices)


def table_commands(rows: list[list[str]]) -> set[str]:
    return {row[0].strip("`") for row in rows}


def test_the_readme_is_a_guide_of_at_most_300_lines_with_the_set_up_first():
    lines = README.read_text().splitlines()
    assert len(lines) <= MAX_README_LINES
    first = "\n".join(lines[:FIRST_SCREEN_LINES])
    assert "docs/headline.png" in first
    assert f"    {MAIN_JOB}" in lines[:FIRST_SCREEN_LINES]
    assert f"    {TESTS}" in lines[:FIRST_SCREEN_LINES]
    assert f"    {FULL}" in lines


def test_ci_runs_the_full_command_the_readme_gives():
    assert FULL.replace(".venv/bin/python -m pytest ", "") in (REPO / ".ci" / "run").read_text()


def test_the_readme_names_every_command_with_an_example():
    text = README.read_text()
    start = text.index("| command | what it does | example |")
    rows = [[c.strip() for c in line.strip().strip("|").split("|")] for line in text[start:].splitlines()[2:]
            if line.startswith("|")][:len(commands()) + 1]
    rows = rows[:next((i for i, r in enumerate(rows) if not r[0].startswith("`")), len(rows))]
    assert table_commands(rows) == commands()
    for name, _, example in rows:
        assert example.startswith(f"`shadebench {name.strip('`')} "), example


def test_the_design_names_every_command():
    assert table_commands(design_table("command")) == commands()


def test_the_design_schema_history_reaches_the_version_written():
    from bench.results.schema import SCHEMA_VERSION
    versions = [int(row[0]) for row in design_table("version")]
    assert versions == list(range(1, SCHEMA_VERSION + 1))


def test_the_readme_points_to_the_method_and_the_measurements():
    text = README.read_text()
    for name in ("docs/METHOD.md", "docs/MEASUREMENTS.md", "docs/DESIGN.md"):
        assert name in text and (REPO / name).is_file()


def test_docstrings_point_to_measurements_that_exist():
    """Every `docs/MEASUREMENTS.md, NAME` a comment or docstring of the code points to is a section there."""
    sections = set(re.findall(r"^## (.+)$", (REPO / "docs" / "MEASUREMENTS.md").read_text(), re.MULTILINE))
    pointers = set()
    for package in ("bench", "meshes", "shading", "reports"):
        for path in (REPO / package).rglob("*.py"):
            text = " ".join(path.read_text().replace("#:", " ").replace("#", " ").split())
            pointers |= {(path.name, m) for m in re.findall(r"docs/MEASUREMENTS\.md, ([^)]+?)\)", text)}
    assert pointers, "no pointer found: the check checks nothing"
    named = sections | {name for section in sections for name in section.split(", ")}
    missing = sorted(f"{file}: {name}" for file, name in pointers if name not in named)
    assert not missing, f"pointed to but not a section of docs/MEASUREMENTS.md: {missing}"
