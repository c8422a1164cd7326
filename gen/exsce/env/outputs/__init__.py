"""Artefacts of a plan, one module each; :func:`write_all` writes a selection all-or-nothing."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from exsce.env.geometry import Geometry
from exsce.env.outputs import jsonld, mesh, occupancy, picture, worlds
from exsce.env.outputs.staging import move_files, staging_folder
from exsce.errors import UsageError


@dataclass(frozen=True)
class Options:
    """Parameters of the outputs (only the map has any)."""

    map: occupancy.MapConfig = field(default_factory=occupancy.MapConfig)


Writer = Callable[[Geometry, Path, Options], list[Path]]
OUTPUTS: dict[str, Writer] = {
    "mesh": lambda geom, out, opts: mesh.write(geom, out),
    "map": lambda geom, out, opts: occupancy.write(geom, out, opts.map),
    "jsonld": lambda geom, out, opts: jsonld.write(geom, out),
    "sdf": lambda geom, out, opts: worlds.write_sdf(geom, out),
    "mjcf": lambda geom, out, opts: worlds.write_mjcf(geom, out),
    "picture": lambda geom, out, opts: picture.write(geom, out),
}


def write_all(geom: Geometry, out: Path, which: list[str] | None = None, options: Options | None = None) -> list[Path]:
    """Write the selected outputs (all by default) under ``out``, with ``options``.

    Everything is written into a temporary folder beside ``out`` first; only when every writer succeeded
    are the files moved into place (each move atomic), so a failure leaves nothing half-written.
    """
    which = which if which else list(OUTPUTS)
    unknown = [w for w in which if w not in OUTPUTS]
    if unknown:
        raise UsageError(f"unknown output(s) {', '.join(unknown)}; choose from {', '.join(OUTPUTS)}")
    out = Path(out)
    with staging_folder(out) as tmp:
        opts = options or Options()
        written = [p for name in which for p in OUTPUTS[name](geom, tmp, opts)]
        return move_files(tmp, out, written)
