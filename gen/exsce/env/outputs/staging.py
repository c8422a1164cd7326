"""All-or-nothing output folders: everything is written into a temporary folder beside the
target first and moved into place only when every writer succeeded."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

from exsce.errors import UsageError


@contextmanager
def staging_folder(out: Path) -> Iterator[Path]:
    """A fresh temporary folder beside ``out`` (same file system, so moves are atomic renames);
    whatever was not moved out of it is removed at the end, also on failure."""
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    parent = out.resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{out}: the folder {parent} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        yield tmp
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def move_files(tmp: Path, out: Path, written: list[Path]) -> list[Path]:
    """Move the ``written`` files of the staging folder ``tmp`` to the same places under ``out``
    (the whole folder in one rename when ``out`` does not exist yet); other files in ``out`` stay."""
    if not out.exists():
        os.replace(tmp, out)
        return [out / p.relative_to(tmp) for p in written]
    final = []
    for p in written:
        dest = out / p.relative_to(tmp)
        dest.parent.mkdir(parents=True, exist_ok=True)
        os.replace(p, dest)
        final.append(dest)
    return final
