"""The student edition of the book: every chapter with the reference solutions removed and the checks kept.

    python -m moirl_lite.student book _build/student      # or: make student

Exercises are three tagged cells (:mod:`moirl_lite.exercises`, Chapter 0). The student edition drops each
``exercise-solution`` cell, keeps the stub and the check, and tags the check ``raises-exception`` so that a
notebook with an unsolved exercise still runs to its end (the check's error shows under it). Outputs are
cleared and the other files of the book (pages, figures) are copied as they are. The book itself is never
modified: the output folder may not be the book's folder or lie inside it.
"""

from __future__ import annotations

import json
import shutil
import sys
from pathlib import Path

NOTE = ("> **Student edition.** The reference solutions of this chapter's exercises are removed. Write your "
        "answer in each exercise's stub; the cell after it checks it and says which input it gets wrong.\n")


def strip_solutions(notebook: dict) -> tuple[dict, int]:
    """``notebook`` without its ``exercise-solution`` cells, checks tagged ``raises-exception``, no outputs.

    Returns the new notebook and the number of solutions removed."""
    cells, removed = [], 0
    for cell in notebook["cells"]:
        tags = list(cell.get("metadata", {}).get("tags", []))
        if "exercise-solution" in tags:
            removed += 1
            continue
        cell = json.loads(json.dumps(cell))  # a copy: the book's notebook stays as it is
        if "exercise-check" in tags and "raises-exception" not in tags:
            cell.setdefault("metadata", {})["tags"] = [*tags, "raises-exception"]
        if cell["cell_type"] == "code":
            cell["outputs"], cell["execution_count"] = [], None
        cells.append(cell)
    if removed:
        cells.insert(0, {"cell_type": "markdown", "metadata": {}, "source": [NOTE]})
    return {**notebook, "cells": cells}, removed


def student_edition(book, out) -> dict[str, int]:
    """Write the student edition of ``book`` (a folder) into ``out``; returns the solutions removed per notebook."""
    book, out = Path(book).resolve(), Path(out).resolve()
    if not book.is_dir():
        raise ValueError(f"{book}: not a folder of notebooks.")
    if out == book or book in out.parents:
        raise ValueError(f"{out}: the student edition may not be written into the book's own folder {book}.")
    removed = {}
    for src in sorted(book.rglob("*")):
        if src.is_dir() or ".ipynb_checkpoints" in src.parts:
            continue
        dst = out / src.relative_to(book)
        dst.parent.mkdir(parents=True, exist_ok=True)
        if src.suffix == ".ipynb":
            notebook, removed[src.name] = strip_solutions(json.loads(src.read_text()))
            dst.write_text(json.dumps(notebook, indent=1, ensure_ascii=False) + "\n")
        else:
            shutil.copy2(src, dst)
    return removed


def main(argv: list[str] | None = None) -> int:
    args = sys.argv[1:] if argv is None else argv
    if len(args) != 2:
        print("usage: python -m moirl_lite.student BOOK_FOLDER OUT_FOLDER", file=sys.stderr)
        return 2
    try:
        removed = student_edition(*args)
    except ValueError as err:
        print(f"python -m moirl_lite.student: error: {err}", file=sys.stderr)
        return 2
    print(f"wrote {args[1]}: {sum(removed.values())} reference solutions removed from {len(removed)} notebooks")
    return 0


if __name__ == "__main__":
    sys.exit(main())
