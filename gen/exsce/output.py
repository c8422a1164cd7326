"""The one output writer of every exsce command (exsce-gen, exsce-env, exsce-bdd).

A generation into a folder (:class:`OutputTree`, :func:`write_tree`) writes every file to a
temporary file beside its target first and renames them into place only when all are written
(each rename atomic): a failure or Ctrl-C leaves the folder as it was and removes the folders the
generation created. What it wrote (path and SHA-256) is recorded in ``DIR/.exsce-manifest``; a
generation removes the files an earlier one recorded in the folders it owns (``prune``) that it
no longer generates and that are unchanged since. Files exsce did not record (a user's
``build/`` folder, notes, ...) and recorded files the user has edited are never removed.
:func:`write_file` writes one user-named file atomically.

Nothing is written outside the output root: a relative name is refused when a component is
empty, ``.``, ``..``, holds a path separator or a control character (:func:`name_problem`), or
when its folder, symbolic links resolved, leads out of the root (:func:`inside`). Missing
folders are created with the umask's mode, as are files (``0666 & ~umask``); a dangling symbolic
link or a file in the way is refused. Failures on the user's paths (no such folder, permission
denied, ...) become a :class:`~exsce.errors.UsageError` that names the path and the reason.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import stat
import tempfile
from collections.abc import Iterable, Mapping
from pathlib import Path
from types import TracebackType

from exsce.errors import UsageError

#: Name of the manifest that :class:`OutputTree` keeps in the output folder.
MANIFEST = ".exsce-manifest"
_MANIFEST_HEADER = (
    "# Files exsce generated into this folder (SHA-256, path); a later generation removes those it no\n"
    "# longer generates, unless they were changed since. Other files (e.g. build/) are never touched.\n"
)

Data = str | bytes


def name_problem(name: str) -> str | None:
    """Why ``name`` cannot be one component of an output path (None when it can)."""
    if not name:
        why = "it is empty"
    elif name.startswith("/"):
        why = "it is an absolute path"
    elif name in (".", ".."):
        why = f"it is {name!r}"
    elif "/" in name or "\\" in name:
        why = "it contains a path separator"
    elif any(ord(c) < 32 or ord(c) == 127 for c in name):
        why = "it contains a control character"
    else:
        return None
    return f"{name!r} cannot be a file name: {why}"


def _relative_problem(rel: str) -> str | None:
    """Why ``rel`` is not a plain relative POSIX path (None when it is)."""
    if rel.startswith("/"):
        return name_problem(rel)
    if rel == MANIFEST:
        return f"{rel!r} is exsce's manifest"
    return next((p for p in map(name_problem, rel.split("/")) if p), None)


def inside(root: Path, rel: str) -> Path:
    """``root / rel``, checked to stay inside ``root``: ``rel`` is a plain relative path and its
    folder, symbolic links resolved, lies in ``root``; raises UsageError otherwise."""
    problem = _relative_problem(rel)
    if problem:
        raise UsageError(f"{root}: refusing to write {rel!r}: {problem}")
    path = root / rel
    if not path.parent.resolve().is_relative_to(root.resolve()):
        raise UsageError(f"{path}: refusing to write there: a symbolic link on the way leads out of {root}")
    return path


def _reason(exc: OSError) -> str:
    return exc.strerror or type(exc).__name__


def _file_mode() -> int:
    """The mode a new file gets from ``open()`` under the current umask (0o666 & ~umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return 0o666 & ~mask


def _bytes(data: Data) -> bytes:
    return data.encode("utf-8") if isinstance(data, str) else data


def _digest(data: Data) -> str:
    return hashlib.sha256(_bytes(data)).hexdigest()


def _path_error(exc: OSError, path: Path) -> UsageError:
    """A failure on a user's path that no step named more precisely (e.g. stat() in a locked folder)."""
    return UsageError(f"{os.fsdecode(exc.filename) if exc.filename else path}: {_reason(exc)}")


def _missing_folders(folder: Path, named: Path) -> list[Path]:
    """The folders to create for ``folder``, outermost last; raises (naming the output ``named``) when a
    file or a dangling link is in the way."""
    missing = []
    p = folder
    while not p.is_dir():
        if p.is_symlink() and not p.exists():
            why = f"{p} is a symbolic link to {os.readlink(p)!r}, which does not exist"
            raise UsageError(f"{named}: cannot create the folder: {why}")
        if p.exists():
            raise UsageError(f"{named}: cannot create the folder: {p} exists and is not a folder")
        missing.append(p)
        if p.parent == p:
            break
        p = p.parent
    return missing


def check_folder(folder: Path | str) -> None:
    """Raise UsageError when ``folder`` cannot be an output folder (nothing is created)."""
    folder = Path(folder)
    try:
        _missing_folders(folder, folder)
    except OSError as exc:
        raise _path_error(exc, folder) from None


def _make_folder(folder: Path, created: list[Path], named: Path | None = None) -> None:
    """``mkdir -p`` that records the folders it creates and reports failures on the output ``named``."""
    named = named or folder
    for p in reversed(_missing_folders(folder, named)):
        try:
            p.mkdir()
        except OSError as exc:
            raise UsageError(f"{named}: cannot create the folder {p}: {_reason(exc)}") from None
        created.append(p)


def _remove_folders(created: list[Path]) -> None:
    for folder in reversed(created):
        with contextlib.suppress(OSError):  # not empty: someone else wrote there meanwhile
            folder.rmdir()


def _write_temp(path: Path, data: Data, mode: int) -> Path:
    """Write ``data`` into a new temporary file beside ``path``; returns its name."""
    try:
        fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    except OSError as exc:
        raise UsageError(f"{path}: cannot write into {path.parent}: {_reason(exc)}") from None
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(_bytes(data))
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


def replace_file(path: Path, data: Data) -> None:
    """Replace ``path`` itself (a symbolic link there is replaced, not followed) atomically, in an existing folder."""
    _rename(_write_temp(path, data, _file_mode()), path)


def _write_in_place(path: Path, data: Data) -> None:
    """Write into an existing non-regular file (``/dev/stdout``, a pipe): it cannot be replaced."""
    try:
        with open(path, "wb") as f:
            f.write(_bytes(data))
    except OSError as exc:
        raise UsageError(f"{path}: cannot write: {_reason(exc)}") from None


def write_file(path: Path | str, data: Data) -> Path:
    """Write one user-named file; returns ``path``.

    A regular file (new or existing; a symbolic link is followed) is written atomically
    (temporary file + rename) with the umask's mode, its missing folders created; an existing
    device or pipe such as ``/dev/stdout`` is written in place, never replaced.
    """
    path = Path(path)
    try:
        return _write_file(path, data)
    except OSError as exc:
        raise _path_error(exc, path) from None


def _write_file(path: Path, data: Data) -> Path:
    if path.is_symlink() and not path.exists():
        raise UsageError(f"{path}: cannot write: a symbolic link to {os.readlink(path)!r}, which does not exist")
    info = path.stat() if path.exists() else None
    if info is not None and not stat.S_ISREG(info.st_mode) and not stat.S_ISDIR(info.st_mode):
        _write_in_place(path, data)
        return path
    target = Path(os.path.realpath(path)) if path.is_symlink() else path
    if target.is_dir():
        raise UsageError(f"{path}: is a directory")
    created: list[Path] = []
    try:
        _make_folder(target.parent, created, path)
        replace_file(target, data)
    except BaseException:
        _remove_folders(created)
        raise
    return path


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
        if _relative_problem(rel) is None:
            entries[rel] = digest
    return entries


def _remove_stale(out: Path, stale: Mapping[str, str]) -> None:
    """Remove unchanged files of an earlier generation, and the folders that this leaves empty."""
    for rel in sorted(stale, reverse=True):
        try:
            path = inside(out, rel)
        except UsageError:
            continue  # a folder replaced by a link out of the output folder: not ours to clean
        try:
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


class OutputTree:
    """One generation into the folder ``out``, all or nothing::

        with OutputTree(out) as tree:
            tree.add("src/a.c", text)  # written to a temporary file beside out/src/a.c now
        tree.paths                     # renamed into place when the block ended without an exception

    An exception in the block removes the temporary files and the folders the generation
    created, and leaves the rest of ``out`` as it was. ``prune``: the folders (relative to
    ``out``; ``""`` is all of it) the generation owns: the files an earlier generation recorded
    there and this one does not write are removed, unless they changed since.
    """

    def __init__(self, out: Path | str, prune: Iterable[str] = ("",)) -> None:
        self.out = Path(out)
        self.prune = set(prune)
        self.paths: list[Path] = []
        self._created: list[Path] = []
        self._temps: dict[str, Path] = {}
        self._digests: dict[str, str] = {}
        self._previous: dict[str, str] = {}
        self._mode = _file_mode()

    def __enter__(self) -> OutputTree:
        try:
            _make_folder(self.out, self._created)
            self._previous = read_manifest(self.out)
        except OSError as exc:
            self._abort()
            raise _path_error(exc, self.out) from None
        except BaseException:
            self._abort()
            raise
        return self

    def add(self, rel: str, data: Data) -> Path:
        """Stage the file ``out/rel``; returns its final path."""
        path = inside(self.out, rel)
        if rel in self._temps:
            raise UsageError(f"{path}: generated twice")
        try:
            _make_folder(path.parent, self._created)
            if path.is_dir() and not path.is_symlink():
                raise UsageError(f"{path}: is a directory, exsce needs to write a file there")
        except OSError as exc:
            raise _path_error(exc, path) from None
        self._temps[rel] = _write_temp(path, data, self._mode)
        self._digests[rel] = _digest(data)
        return path

    def _owns(self, rel: str) -> bool:
        return any(p in ("", rel) or rel.startswith(p + "/") for p in self.prune)

    def _abort(self) -> None:
        for tmp in self._temps.values():
            tmp.unlink(missing_ok=True)
        _remove_folders(self._created)

    def __exit__(self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None) -> None:
        if kind is not None:
            self._abort()
            return
        try:
            self._commit()
        except OSError as err:
            raise _path_error(err, self.out) from None

    def _commit(self) -> None:
        manifest = self.out / MANIFEST
        written = self._digests
        try:
            # Until the renames are done, the manifest lists old and new files, so an interruption
            # leaves nothing generated that the next generation would not know about.
            replace_file(manifest, _manifest_text({**self._previous, **written}))
        except BaseException:
            self._abort()
            raise
        rels = sorted(self._temps)
        for k, rel in enumerate(rels):
            try:
                _rename(self._temps[rel], self.out / rel)
            except BaseException:
                for later in rels[k + 1 :]:
                    self._temps[later].unlink(missing_ok=True)
                raise
        old = {rel: d for rel, d in self._previous.items() if rel not in written}
        _remove_stale(self.out, {rel: d for rel, d in old.items() if self._owns(rel)})
        kept = {rel: d for rel, d in old.items() if not self._owns(rel)}
        replace_file(manifest, _manifest_text({**kept, **written}))
        self.paths = [self.out / rel for rel in rels]


def write_tree(out_dir: Path | str, files: Mapping[str, Data], prune: Iterable[str] = ("",)) -> list[Path]:
    """Write the generation ``files`` (relative POSIX path -> content) into ``out_dir`` with an
    :class:`OutputTree` owning ``prune``; returns the written paths, sorted."""
    with OutputTree(out_dir, prune) as tree:
        for rel in sorted(files):
            tree.add(rel, files[rel])
    return tree.paths
