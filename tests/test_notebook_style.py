"""The book's code reads in its column: visible cells of at most 25 lines, lines of at most 88 characters,
and ruff's lint and format clean on every notebook (book/ruff.toml)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BOOK = Path(__file__).resolve().parent.parent / "book"
NOTEBOOKS = sorted(BOOK.glob("*.ipynb"))
HIDDEN = {"remove-input", "remove-cell", "hide-input", "hide-cell"}
MAX_VISIBLE_LINES, MAX_WIDTH = 25, 88


def code_cells(path: Path):
    for i, cell in enumerate(json.loads(path.read_text())["cells"]):
        if cell["cell_type"] == "code":
            yield i, "".join(cell["source"]).splitlines(), set(cell.get("metadata", {}).get("tags", []))


def too_long(path: Path) -> list[str]:
    return [f"cell {i}: {len(lines)} lines" for i, lines, tags in code_cells(path)
            if not tags & HIDDEN and len(lines) > MAX_VISIBLE_LINES]


def too_wide(path: Path) -> list[str]:
    return [f"cell {i}: {line.strip()[:60]}… ({len(line)})" for i, lines, _ in code_cells(path)
            for line in lines if len(line) > MAX_WIDTH]


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_visible_cells_are_short_and_no_line_is_wider_than_the_column(path):
    assert not too_long(path), f"{path.name}: visible code cells over {MAX_VISIBLE_LINES} lines"
    assert not too_wide(path), f"{path.name}: code lines over {MAX_WIDTH} characters"


def test_the_checks_catch_a_long_cell_and_a_wide_line(tmp_path):
    cell = {"cell_type": "code", "metadata": {}, "outputs": [], "execution_count": None}
    notebook = {"cells": [{**cell, "source": "\n".join(["x = 1"] * 26)},
                          {**cell, "source": "\n".join(["y = 2"] * 40), "metadata": {"tags": ["hide-input"]}},
                          {**cell, "source": "z = '" + "a" * 90 + "'"}], "metadata": {}, "nbformat": 4,
                "nbformat_minor": 5}
    path = tmp_path / "nb.ipynb"
    path.write_text(json.dumps(notebook))
    assert too_long(path) == ["cell 0: 26 lines"]  # the hidden 40-line cell is allowed
    assert len(too_wide(path)) == 1 and too_wide(path)[0].startswith("cell 2:")


@pytest.mark.parametrize("command", [["check"], ["format", "--check"]], ids=["lint", "format"])
def test_ruff_is_clean_on_the_notebooks(command):  # ruff is pinned in requirements.txt
    result = subprocess.run([sys.executable, "-m", "ruff", *command, str(BOOK)], capture_output=True, text=True,
                            cwd=BOOK.parent)
    assert result.returncode == 0, result.stdout + result.stderr


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.stem)
def test_cell_ids_are_unique(path):  # nbformat renames duplicates with a warning; the book's links need them fixed
    ids = [cell.get("id") for cell in json.loads(path.read_text())["cells"]]
    assert len(set(ids)) == len(ids) and all(ids), f"{path.name}: repeated or missing cell ids"
