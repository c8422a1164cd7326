"""Writing what exsce generates: atomic files, umask-respecting modes, a manifest per output folder.

Every file is written to a temporary file in its own folder and renamed over the target, so a
reader never sees a half-written file. :func:`write_tree` writes a whole generated project:
all temporary files first (a failure removes them and leaves the folder as it was), then the
renames; it records what it wrote (path and SHA-256) in ``DIR/.exsce-manifest`` and, on
regeneration, removes the files an earlier generation recorded there that are not generated
now and are unchanged since. Files exsce did not record (a user's ``build/`` folder, notes,
...) and recorded files the user has edited are never removed.

Failures on the user's paths (no such folder, permission denied, a file where a folder is
needed, ...) become a :class:`~exsce.errors.UsageError` that names the path and the reason.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import tempfile
from collections.abc import Mapping
from pathlib import Path, PurePosixPath

from exsce.errors import UsageError

#: Name of the manifest that :func:`write_tree` keeps in the output folder.
MANIFEST = ".exsce-manifest"
_MANIFEST_HEADER = (
    "# Files exsce-gen generated into this folder (SHA-256, path); the next generation into it removes\n"
    "# those it no longer generates, unless they were changed since. Other files (e.g. build/) are never touched.\n"
)


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _file_mode() -> int:
    """The mode a new file gets from ``open()`` under the current umask (0o666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _check_writable_target(path: Path) -> None:
    if path.is_dir() and not path.is_symlink():
        raise UsageError(f"{path}: is a directory")
    parent = path.parent
    if not parent.exists():
        raise UsageError(f"{path}: the folder {parent} does not exist")
    if not parent.is_dir():
        raise UsageError(f"{path}: {parent} is not a folder")


def _write_temp(path: Path, data: str | bytes, mode: int) -> Path:
    """Write ``data`` into a new temporary file beside ``path``; returns its name."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"{path}: cannot write into {path.parent}: {_reason(exc)}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
            os.fchmod(f.fileno(), mode)
    except OSError as exc:
        Path(tmp).unlink(missing_ok=True)
        raise UsageError(f"{path}: cannot write: {_reason(exc)}") from None
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise
    return Path(tmp)


def _rename(tmp: Path, path: Path) -> None:
    try:
        os.replace(tmp, path)
    except OSError as exc:
        tmp.unlink(missing_ok=True)
        raise UsageError(f"{path}: cannot write: {_reason(exc)}") from None


def _write_in_place(path: Path, data: str | bytes) -> None:
    """Write into an existing non-regular file (``/dev/stdout``, a pipe): it cannot be replaced."""
    try:
        with open(path, "wb") as f:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
    except OSError as exc:
        raise UsageError(f"{path}: cannot write: {_reason(exc)}") from None


def _path_error(exc: OSError, path: Path) -> UsageError:
    """A failure on a user's path that no step named more precisely (e.g. stat() in a locked folder)."""
    return UsageError(f"{os.fsdecode(exc.filename) if exc.filename else path}: {_reason(exc)}")


def write_file(path: Path | str, data: str | bytes) -> Path:
    """Write one user-named file; returns ``path``.

    A regular file (new or existing; a symbolic link is followed) is written atomically
    (temporary file + rename) with the umask's mode; an existing device or pipe such as
    ``/dev/stdout`` is written in place, never replaced.
    """
    path = Path(path)
    try:
        return _write_file(path, data)
    except OSError as exc:
        raise _path_error(exc, path) from None


def _write_file(path: Path, data: str | bytes) -> Path:
    info = path.stat() if path.exists() else None
    if info is not None and not stat.S_ISREG(info.st_mode) and not stat.S_ISDIR(info.st_mode):
        _write_in_place(path, data)
        return path
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    _check_writable_target(target)
    _rename(_write_temp(target, data, _file_mode()), target)
    return path


def _make_folder(folder: Path, created: list[Path]) -> None:
    """``mkdir -p`` that records the folders it creates and reports failures on the user's path."""
    missing = []
    p = folder
    while not p.is_dir():
        if p.exists() or p.is_symlink():
            raise UsageError(f"{folder}: cannot create the folder: {p} exists and is not a folder")
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    for p in reversed(missing):
        try:
            p.mkdir()
        except OSError as exc:
            raise UsageError(f"{folder}: cannot create the folder: {_reason(exc)}") from None
        created.append(p)


def _digest(data: str | bytes) -> str:
    return hashlib.sha256(data.encode("utf-8") if isinstance(data, str) else data).hexdigest()


def _manifest_text(entries: Mapping[str, str]) -> str:
    return _MANIFEST_HEADER + "".join(f"{entries[r]}  {r}\n" for r in sorted(entries))


def read_manifest(out_dir: Path | str) -> dict[str, str]:
    """The files recorded in ``out_dir``'s manifest: relative path -> SHA-256 (empty when none).

    Only plain relative paths inside ``out_dir`` are returned, so that a damaged or edited
    manifest can never make exsce remove a file outside the folder.
    """
    path = Path(out_dir) / MANIFEST
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except FileNotFoundError:
        return {}
    except (OSError, UnicodeDecodeError) as exc:
        reason = _reason(exc) if isinstance(exc, OSError) else "not UTF-8 text"
        raise UsageError(f"{path}: cannot be read: {reason}") from None
    entries = {}
    for line in lines:
        digest, _, rel = line.partition("  ")
        if line.startswith("#") or len(digest) != 64 or any(c not in "0123456789abcdef" for c in digest):
            continue
        p = PurePosixPath(rel)
        if not rel or p.is_absolute() or ".." in p.parts or str(p) != rel or rel == MANIFEST:
            continue
        entries[rel] = digest
    return entries


def _check_relative(rel: str) -> None:
    p = PurePosixPath(rel)
    if p.is_absolute() or ".." in p.parts or str(p) != rel or rel in (".", MANIFEST):
        raise ValueError(f"not a plain relative path: {rel!r}")


def _remove_stale(out: Path, stale: Mapping[str, str]) -> None:
    """Remove unchanged files of an earlier generation, and the folders that this leaves empty."""
    root = out.resolve()
    for rel in sorted(stale, reverse=True):
        path = out / rel
        try:
            if not path.parent.resolve().is_relative_to(root):
                continue  # a folder replaced by a link out of the output folder: not ours to clean
            if path.is_symlink() or not path.is_file() or _digest(path.read_bytes()) != stale[rel]:
                continue  # changed since exsce wrote it: the user's now
            path.unlink()
            parent = path.parent
            while parent != out and parent.is_dir() and not any(parent.iterdir()):
                parent.rmdir()
                parent = parent.parent
        except FileNotFoundError:
            continue
        except OSError as exc:
            raise UsageError(f"{path}: cannot remove this file of an earlier generation: {_reason(exc)}") from None


def write_tree(out_dir: Path | str, files: Mapping[str, str | bytes]) -> list[Path]:
    """Write a generated project into ``out_dir``; returns the written paths, sorted.

    ``files`` maps relative POSIX paths to contents. All files are first written to
    temporary files (a failure removes them and any folder this call created), then
    renamed into place; the manifest ``out_dir/.exsce-manifest`` then lists exactly
    ``files``, and the files an earlier generation listed there but ``files`` lacks are
    removed unless they changed since. Nothing else in ``out_dir`` is touched.
    """
    out = Path(out_dir)
    rels = sorted(files)
    for rel in rels:
        _check_relative(rel)
    try:
        return _write_tree(out, rels, files)
    except OSError as exc:
        raise _path_error(exc, out) from None


def _write_tree(out: Path, rels: list[str], files: Mapping[str, str | bytes]) -> list[Path]:
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a directory")
    created: list[Path] = []
    temps: list[tuple[Path, Path]] = []
    mode = _file_mode()
    try:
        _make_folder(out, created)
        previous = read_manifest(out)
        for rel in rels:
            path = out / rel
            _make_folder(path.parent, created)
            if path.is_dir() and not path.is_symlink():
                raise UsageError(f"{path}: is a directory, exsce-gen needs to write a file there")
            temps.append((_write_temp(path, files[rel], mode), path))
        written = {rel: _digest(files[rel]) for rel in rels}
        manifest = out / MANIFEST
        # Until the renames are done, the manifest lists old and new files, so an interruption
        # leaves nothing generated that the next generation would not know about.
        _rename(_write_temp(manifest, _manifest_text({**previous, **written}), mode), manifest)
    except BaseException:
        for tmp, _ in temps:
            tmp.unlink(missing_ok=True)
        for folder in reversed(created):
            with contextlib.suppress(OSError):  # not empty: someone else wrote there meanwhile
                folder.rmdir()
        raise
    for k, (tmp, path) in enumerate(temps):
        try:
            _rename(tmp, path)
        except BaseException:
            for later, _ in temps[k + 1 :]:
                later.unlink(missing_ok=True)
            raise
    _remove_stale(out, {rel: d for rel, d in previous.items() if rel not in written})
    _rename(_write_temp(manifest, _manifest_text(written), mode), manifest)
    return [out / rel for rel in rels]
