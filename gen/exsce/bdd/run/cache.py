"""The build cache of scenario targets: a generated project is built once per content hash.

The key is the SHA-256 of every generated file (path and content), the target and the build
settings, so a changed gain (another controller source) is another key and an unchanged sweep
recompiles nothing. ``<cache_dir>/<target>/<key>/`` holds the project and its build; a marker
file written last makes an entry complete, and an ``fcntl`` lock per key lets concurrent jobs
wait for one build instead of building twice. A crashed build leaves no marker: the next user
wipes and rebuilds it.
"""

from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import shutil
import subprocess
from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from pathlib import Path

from exsce.errors import ExsceError
from exsce.output import replace_file, write_tree

BUILD_MARKER = ".exsce-build-complete"


@dataclass(frozen=True)
class BuildInfo:
    """A built project: its folder, its key and whether this call found it already built."""

    path: Path
    key: str
    cached: bool


def content_key(target: str, files: Mapping[str, str | bytes], settings: Mapping[str, object]) -> str:
    """The cache key of a project: its files, the target and the build settings."""
    h = hashlib.sha256()
    h.update(json.dumps({"target": target, "settings": dict(settings)}, sort_keys=True).encode())
    for rel in sorted(files):
        data = files[rel]
        h.update(b"\0" + rel.encode() + b"\0")
        h.update(data.encode() if isinstance(data, str) else data)
    return h.hexdigest()[:24]


#: Set while a fork server warms up (:func:`no_builds`): a project not in the cache is not built then.
_NO_BUILDS = False


class BuildDeferred(ExsceError):
    """A project was not in the cache while builds were off (a fork server's warm-up): the job builds it."""


@contextlib.contextmanager
def no_builds() -> Iterator[None]:
    """Within: :func:`cached_project` only finds built projects and raises :class:`BuildDeferred` for the others.

    A fork server's warm-up runs a job only to fill its process's caches: a build there would happen outside
    any job (beyond its timeout, missing from its record: the job would then find it "cached"), so the build is
    left to the job, as in the per-process runner."""
    global _NO_BUILDS
    old, _NO_BUILDS = _NO_BUILDS, True
    try:
        yield
    finally:
        _NO_BUILDS = old


def cached_project(
    cache_dir: Path | str,
    target: str,
    files: Mapping[str, str | bytes],
    build: Callable[[Path], None],
    settings: Mapping[str, object] | None = None,
) -> BuildInfo:
    """The built project of ``files``: from the cache, or written and built by ``build(folder)`` now.

    ``build`` raises on failure (the entry stays incomplete and is rebuilt next time).
    """
    settings = dict(settings or {})
    key = content_key(target, files, settings)
    root = Path(cache_dir) / target
    root.mkdir(parents=True, exist_ok=True)
    folder = root / key
    if _NO_BUILDS:
        if (folder / BUILD_MARKER).is_file():
            return BuildInfo(folder, key, True)
        raise BuildDeferred(f"{target} project {key} is not built yet")
    with open(root / f"{key}.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        if (folder / BUILD_MARKER).is_file():
            return BuildInfo(folder, key, True)
        if folder.exists():
            shutil.rmtree(folder)
        write_tree(folder, files)
        build(folder)
        replace_file(folder / BUILD_MARKER, key + "\n")
    return BuildInfo(folder, key, False)


class TargetBuildError(ExsceError):
    """A generated target project did not configure or build (the message holds the log's tail)."""


def cmake_build(folder: Path, build_type: str = "Release", jobs: int = 2, timeout_s: float = 900.0) -> Path:
    """Configure and build the CMake project in ``folder`` into ``folder/build``; returns the build folder."""
    build = folder / "build"
    for cmd in (
        ["cmake", "-S", str(folder), "-B", str(build), f"-DCMAKE_BUILD_TYPE={build_type}"],
        ["cmake", "--build", str(build), "-j", str(jobs)],
    ):
        try:
            proc = subprocess.run(cmd, capture_output=True, text=True, timeout=timeout_s, check=False)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise TargetBuildError(f"{folder}: {' '.join(cmd[:2])} failed: {exc}") from None
        if proc.returncode != 0:
            tail = "\n".join((proc.stdout + proc.stderr).splitlines()[-30:])
            raise TargetBuildError(f"{folder}: {' '.join(cmd[:2])} failed (status {proc.returncode}):\n{tail}")
    return build
