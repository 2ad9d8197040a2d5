"""Writing files without losing any: atomic writes, and output paths checked before work starts.

Every file the library writes (results, demonstrations, actors, checkpoints) goes to a fresh temporary name
beside its destination and is renamed over it only when complete, so an interrupted write leaves the old file,
and no other file of the user's is touched. The command line checks its outputs against its inputs before it
trains: an output may never replace an input. Taught in Chapter 0 ("When something goes wrong", README).
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path


@contextlib.contextmanager
def atomic_path(path) -> Iterator[Path]:
    """Yield a fresh temporary path beside ``path``; on success it replaces ``path`` in one rename.

    On an error the temporary file is removed and ``path`` is left as it was. The parent folder is created.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".part")
    os.close(fd)
    try:
        yield Path(tmp)
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.remove(tmp)


def check_input(path, flag: str) -> Path:
    """``path`` must be an existing file: ``ValueError`` naming ``flag`` otherwise."""
    p = Path(path)
    if not p.exists():
        raise ValueError(f"{flag} {path}: no such file.")
    if not p.is_file():
        raise ValueError(f"{flag} {path}: not a file.")
    return p


def check_output(path, flag: str, inputs: dict[str, Path] | None = None) -> Path:
    """``path`` can be written: not a folder, no file where a parent folder must be, and not one of ``inputs``
    (flag → path). ``ValueError`` naming the flag otherwise; nothing is created."""
    p = Path(path)
    if p.is_dir():
        raise ValueError(f"{flag} {path}: is a folder; give a file name.")
    _check_parents(p, flag, p.name)
    for other, q in (inputs or {}).items():
        if p.exists() and q.exists() and p.resolve() == q.resolve() or p.absolute() == q.absolute():
            raise ValueError(f"{flag} {path} is also the input {other}; refusing to overwrite an input.")
    return p


def check_folder(path, flag: str) -> Path:
    """``path`` is, or can become, a folder (``--run-dir``)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ValueError(f"{flag} {path}: is a file, not a folder.")
    _check_parents(p, flag, "the folder")
    return p


def _check_parents(p: Path, flag: str, what: str) -> None:
    """The nearest existing parent of ``p`` must be a writable folder."""
    parent = next(q for q in p.absolute().parents if q.exists())
    if not parent.is_dir():
        raise ValueError(f"{flag} {p}: {parent} is a file, so it cannot hold {what}.")
    if not os.access(parent, os.W_OK):
        raise ValueError(f"{flag} {p}: {parent} is not writable.")
