"""Artefacts of a plan, one module each; :func:`write_all` writes a selection all-or-nothing."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from exsce.env.geometry import Geometry
from exsce.env.outputs import jsonld, mesh, occupancy, picture, worlds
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
    (A private helper; exsce.codegen may grow a shared one.)
    """
    which = which if which else list(OUTPUTS)
    unknown = [w for w in which if w not in OUTPUTS]
    if unknown:
        raise UsageError(f"unknown output(s) {', '.join(unknown)}; choose from {', '.join(OUTPUTS)}")
    out = Path(out)
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a folder")
    parent = out.resolve().parent
    if not parent.is_dir():
        raise UsageError(f"{out}: the folder {parent} does not exist")
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", dir=parent))
    try:
        opts = options or Options()
        written = [p for name in which for p in OUTPUTS[name](geom, tmp, opts)]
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
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
