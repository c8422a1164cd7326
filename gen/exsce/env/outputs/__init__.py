"""Artefacts of a plan, one module each (in memory); :func:`write_all` writes a selection all-or-nothing."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from exsce.env.geometry import Geometry
from exsce.env.outputs import jsonld, mesh, occupancy, picture, worlds
from exsce.errors import UsageError
from exsce.output import write_tree


@dataclass(frozen=True)
class Options:
    """Parameters of the outputs (only the map has any)."""

    map: occupancy.MapConfig = field(default_factory=occupancy.MapConfig)


#: An output: the files (relative path -> content) of a plan's geometry.
Output = Callable[[Geometry, Options], dict[str, str | bytes]]
OUTPUTS: dict[str, Output] = {
    "mesh": lambda geom, opts: mesh.files(geom),
    "map": lambda geom, opts: occupancy.files(geom, opts.map),
    "jsonld": lambda geom, opts: jsonld.files(geom),
    "sdf": lambda geom, opts: worlds.sdf_files(geom),
    "mjcf": lambda geom, opts: worlds.mjcf_files(geom),
    "picture": lambda geom, opts: picture.files(geom),
}


def output_files(
    geom: Geometry, which: list[str] | None = None, options: Options | None = None
) -> dict[str, str | bytes]:
    """The files of the selected outputs (all by default), with ``options``: relative path -> content."""
    which = which if which else list(OUTPUTS)
    unknown = [w for w in which if w not in OUTPUTS]
    if unknown:
        raise UsageError(f"unknown output(s) {', '.join(unknown)}; choose from {', '.join(OUTPUTS)}")
    opts = options or Options()
    return {rel: data for name in which for rel, data in OUTPUTS[name](geom, opts).items()}


def write_all(geom: Geometry, out: Path, which: list[str] | None = None, options: Options | None = None) -> list[Path]:
    """Write the selected outputs (all by default) under ``out``, with ``options``; returns the paths, sorted.

    Every file is generated in memory first and written by :func:`exsce.output.write_tree` (all or
    nothing; files of other plans or outputs already in ``out`` stay).
    """
    return write_tree(out, output_files(geom, which, options), prune=())
