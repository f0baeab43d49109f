"""The Python in docs/sweeps.md runs as written; the figures it shows are the shipped studies'."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

DOC = Path(__file__).resolve().parents[1] / "docs" / "sweeps.md"
BLOCKS = re.findall(r"```python\n(.*?)```", DOC.read_text(encoding="utf-8"), flags=re.S)


@pytest.mark.parametrize("block", BLOCKS, ids=[f"block{k}" for k in range(len(BLOCKS))])
def test_python_blocks_run(block):
    exec(compile(block, str(DOC), "exec"), {"__name__": "docs"})


def test_every_figure_the_doc_shows_exists():
    names = re.findall(r"!\[[^]]*\]\(([^)]+)\)", DOC.read_text(encoding="utf-8"))
    assert names and all((DOC.parent / name).stat().st_size > 20_000 for name in names)
