"""Docs are code: every ```python block of README.md and docs/*.md runs, every shell block that runs ``rlc``
runs too (or carries ``<!-- not run: reason -->`` on the line before it), and the README's config reference is
exactly what ``rlc config schema`` prints."""

from __future__ import annotations

import re
import runpy
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from rlc.cli import app
from rlc.experiments.reference import SECTION_MODELS, readme_section, reference_markdown

ROOT = Path(__file__).resolve().parents[1]
DOCS = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
FENCE = re.compile(r"^```(\w*)\n(.*?)^```", re.S | re.M)
SKIP = "<!-- not run:"
RLC = str(Path(sys.executable).with_name("rlc"))


def blocks(path: Path) -> list[tuple[str, str, bool, int]]:
    """(language, code, marked not-run, line) of every fenced block of a Markdown file."""
    text = path.read_text(encoding="utf-8")
    out = []
    for match in FENCE.finditer(text):
        before = text[: match.start()].rstrip("\n").rsplit("\n", 1)[-1]
        out.append((match.group(1), match.group(2), before.startswith(SKIP), text[: match.start()].count("\n") + 1))
    return out


SHELLS = ("", "sh", "bash", "shell", "console")
"""The languages of a shell block (an untagged block counts as one: a file tree or other text is tagged ``text``)."""
RUNS_RLC = re.compile(r"(?:^|[\s/;&|(])rlc(?:\s|$)|-m\s+rlc\b|^make\s+(?:run|test|bench|franka-sim)\b")
"""A command line that runs ``rlc``: the command by any path, ``python -m rlc``, or a make target that runs it."""


def _command(line: str) -> str:
    return line.split("#", 1)[0].strip().removeprefix("$ ")


def _runs_rlc(code: str) -> bool:
    return any(RUNS_RLC.search(_command(line)) for line in code.splitlines())


PYTHON = [(path, line, code) for path in DOCS for language, code, _, line in blocks(path) if language == "python"]
SHELL = [(path, line, code, skip) for path in DOCS for language, code, skip, line in blocks(path)
         if language in SHELLS and _runs_rlc(code)]


def test_the_docs_have_blocks_to_run():
    assert len(PYTHON) >= 4 and len(SHELL) >= 2


@pytest.mark.parametrize(("command", "runs"), [
    ("rlc run examples/minimal.toml", True), (".venv/bin/rlc robot run examples/franka.toml", True),
    ("$ rlc --version", True), ("python -m rlc plot runs/paper", True), ("make run     # sets up .venv", True),
    ("cd runs && rlc plot paper", True), ("pip install rlc-extra", False), ("ls runs/rlc_out", False),
    ("# rlc run in a comment", False)])
def test_a_command_that_runs_rlc_is_recognised(command, runs):
    assert _runs_rlc(command) is runs


@pytest.mark.parametrize(("path", "line", "code"), PYTHON, ids=[f"{p.name}:{n}" for p, n, _ in PYTHON])
def test_python_block_runs(path, line, code, tmp_path, monkeypatch):
    """Each block as a file of its own (Numba's cache needs one), run in a fresh namespace."""
    monkeypatch.chdir(tmp_path)
    script = tmp_path / f"{path.stem}_line{line}.py"
    script.write_text(code, encoding="utf-8")
    runpy.run_path(str(script), run_name="__doc_block__")


@pytest.mark.parametrize(("path", "line", "code", "skip"), SHELL, ids=[f"{p.name}:{n}" for p, n, _, _ in SHELL])
def test_shell_block_runs_or_says_why_not(path, line, code, skip, tmp_path):
    if skip:
        return  # the marker says why (checked to be present: that is this branch)
    shutil.copytree(ROOT / "examples", tmp_path / "examples")
    for command in map(_command, code.splitlines()):
        if not command:
            continue
        assert command.startswith("rlc "), f"{path.name}:{line}: a runnable block holds only rlc commands"
        done = subprocess.run([RLC, *shlex.split(command)[1:]], cwd=tmp_path, capture_output=True, text=True,
                              timeout=300)
        assert done.returncode == 0, f"{path.name}:{line}: {command}\n{done.stderr}"


IMAGE = re.compile(r"!\[[^]]*\]\(([^)]+)\)")


@pytest.mark.parametrize("path", DOCS, ids=[p.name for p in DOCS])
def test_every_figure_a_doc_shows_is_shipped(path):
    """A figure a doc links to is a real picture in the repository (not a placeholder of a few bytes)."""
    for name in IMAGE.findall(path.read_text(encoding="utf-8")):
        figure = path.parent / name
        assert figure.is_file() and figure.stat().st_size > 20_000, f"{path.name}: {name}"


def test_readme_config_reference_is_the_generated_one():
    assert readme_section((ROOT / "README.md").read_text(encoding="utf-8")) == reference_markdown(), \
        "regenerate: python -c \"from rlc.experiments.reference import update_readme; update_readme('README.md')\""


def test_config_schema_prints_every_key_with_type_default_and_description():
    result = CliRunner().invoke(app, ["config", "schema"])
    assert result.exit_code == 0 and result.output == reference_markdown()
    for section, model in SECTION_MODELS:
        for name, field in model.model_fields.items():
            if field.description and "(a table)" in field.description:
                continue
            rows = [row for row in result.output.splitlines() if row.startswith(f"| `{name}` |")]
            assert rows, (section, name)
            assert field.description, (section, name)  # every key documents itself
            assert all(row.count("|") >= 6 for row in rows)
    assert "| `keep_log_spaced` | int | `8` |" in result.output
    assert "| `amplitude_deg` | list of float | `[10.0, 10.0]` | deg |" in result.output
