"""Notebooks: stored without outputs, listed in the table of contents, and reading the fast-mode switch."""

import json
import pathlib

import pytest

ROOT = pathlib.Path(__file__).resolve().parents[1]
NOTEBOOKS = sorted(p for p in (ROOT / "book").rglob("*.ipynb") if ".ipynb_checkpoints" not in p.parts)


def code_cells(path):
    return [c for c in json.loads(path.read_text())["cells"] if c["cell_type"] == "code"]


def test_there_are_notebooks():
    assert NOTEBOOKS, "no notebooks found under book/"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_stored_without_outputs(path):
    for cell in code_cells(path):
        assert not cell.get("outputs"), f"{path.name} has stored outputs: clear them before committing."
        assert cell.get("execution_count") is None, f"{path.name} has execution counts: clear outputs."


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_is_in_the_table_of_contents(path):
    toc = (ROOT / "_toc.yml").read_text()
    assert f"book/{path.stem}" in toc, f"{path.name} is not listed in _toc.yml, so the book would skip it."


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_notebook_reads_the_fast_mode_switch(path):
    source = "\n".join("".join(c["source"]) for c in code_cells(path))
    assert "fast_mode()" in source, f"{path.name} never calls moirl_lite.fast_mode()."
