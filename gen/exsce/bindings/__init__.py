"""Python bindings of the generated solvers: :func:`compile` a model into a shared library
and call its solvers on numpy arrays (one state or a batch). See ``docs/python.md``.

Public API: :func:`compile`, :class:`SolverLibrary`, :class:`BuildError`,
:func:`default_cache_dir`, :data:`DEFAULT_SOLVERS`.
"""

from __future__ import annotations

import os
import stat
import tempfile
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from exsce.bindings.build import (
    NATIVE_CFLAGS,
    PORTABLE_CFLAGS,
    BuildError,
    CacheFolderError,
    build_library,
    compiles_with,
    default_cache_dir,
    default_cflags,
    find_compiler,
)
from exsce.bindings.library import SolverInfo, SolverLibrary
from exsce.bindings.wrappers import batch_source, lane_sources

__all__ = [
    "DEFAULT_SOLVERS",
    "NATIVE_CFLAGS",
    "PORTABLE_CFLAGS",
    "BuildError",
    "SolverLibrary",
    "compile",
    "default_cache_dir",
]

#: the solvers compiled when none are named (ABA is left out for a model whose mass matrix is singular)
DEFAULT_SOLVERS = ("fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian")

_loaded: dict[tuple[Any, ...], SolverLibrary] = {}
_lock = threading.Lock()


def _as_model(model: Any):
    from exsce.model import RobotModel, load_model

    if model is None:
        return load_model().model
    if isinstance(model, RobotModel):
        return model
    if isinstance(model, (str, os.PathLike)):
        path = Path(model)
        if path.suffix.lower() == ".urdf":
            return load_model(urdf=path).model
        return load_model([path]).model
    if isinstance(model, Sequence) and model and all(isinstance(p, (str, os.PathLike)) for p in model):
        return load_model([Path(p) for p in model]).model
    raise TypeError(f"model must be a RobotModel, a JSON-LD or URDF path, or a list of JSON-LD paths, not {model!r}")


def _private_temp_cache() -> Path:
    """``<tmp>/exsce-bindings-<uid>``, created 0700; refused unless it is this user's own
    folder that no one else can write (a library found there is loaded into the process)."""
    path = Path(tempfile.gettempdir()) / f"exsce-bindings-{os.getuid()}"
    try:
        path.mkdir(mode=0o700, exist_ok=True)
        st = os.lstat(path)
    except OSError as e:
        raise CacheFolderError(f"{path}: cannot create the bindings cache folder: {e.strerror or e}") from None
    if not stat.S_ISDIR(st.st_mode) or st.st_uid != os.getuid() or st.st_mode & 0o022:
        raise CacheFolderError(
            f"{path}: not used as the bindings cache: it is not a folder of this user that only this user can write"
        )
    return path


def _build(files: dict[str, str], prefix: str, cc, flags: tuple[str, ...], default: bool, where: Path):
    """:func:`build_library`; when the default native flags fail and the compiler also refuses them on an
    empty file (a driver that takes ``-march=native`` whose compiler proper does not): with the portable
    ones. Any other failure is the build's error."""
    try:
        return build_library(files, prefix, cc, flags, where)
    except CacheFolderError:
        raise
    except BuildError:
        if not default or flags != NATIVE_CFLAGS or compiles_with(cc, flags):
            raise
        return build_library(files, prefix, cc, PORTABLE_CFLAGS, where)


def compile(
    model: Any = None,
    solvers: Sequence[str] | None = None,
    *,
    prefix: str | None = None,
    cache_dir: str | os.PathLike[str] | None = None,
    gravity: Sequence[float] | None = None,
    end_frame: str | None = None,
    compiler: str | None = None,
    cflags: Sequence[str] | None = None,
) -> SolverLibrary:
    """Generate ``solvers`` of ``model``, build them as a shared library (cached) and load it.

    ``model``: a :class:`~exsce.model.RobotModel`, a URDF path (``.urdf``), a JSON-LD path or a
    list of JSON-LD paths composing one model, or None for the embedded Kinova Gen3.
    ``solvers``: solver kinds (default :data:`DEFAULT_SOLVERS`). ``gravity`` (root frame, default
    ``(0, 0, -9.81)``) and ``end_frame`` (default: the model's) are baked into the code.
    ``cache_dir``: default :func:`default_cache_dir` (a temporary folder when that cannot be
    created). ``compiler``: default ``$CC``, else cc, gcc or clang; ``cflags``: optimisation
    and other flags (``-std=c99 -fPIC -shared`` are always used). The default (None) builds for
    this machine, :data:`NATIVE_CFLAGS` (``-O3 -march=native``, no FMA contraction), where the compiler
    takes ``-march=native``, else and with ``EXSCE_BINDINGS_NATIVE=0`` :data:`PORTABLE_CFLAGS` (``-O2``);
    both give the same results bit for bit. A default native build that fails is built portable.

    The library is keyed by the SHA-256 of the generated sources, the compiler and the flags:
    a second call (in any process) with the same inputs loads it without compiling. Raises
    :class:`BuildError` when no compiler is found or the build fails, and the model layer's
    errors for a model that does not load; a model with no movable joint is a
    :class:`~exsce.errors.UsageError`.
    """
    from exsce.codegen import generate_sources
    from exsce.errors import UsageError
    from exsce.synth.solvers import DEFAULT_GRAVITY, SOLVERS, default_end_frame, solvers_defined_for

    robot = _as_model(model)
    if robot.dof == 0:
        raise UsageError(f"{robot.name}: the model has no movable joint: nothing to solve")
    if solvers is None:
        chosen = solvers_defined_for(robot, DEFAULT_SOLVERS)
    else:
        chosen = list(dict.fromkeys(solvers))
        unknown = [s for s in chosen if s not in SOLVERS]
        if unknown:
            raise UsageError(f"unknown solver {unknown[0]!r} (choose from {', '.join(SOLVERS)})")
        chosen = solvers_defined_for(robot, chosen, f"the solver {chosen[0]} was requested")
    g = tuple(float(v) for v in (DEFAULT_GRAVITY if gravity is None else gravity))
    if len(g) != 3:
        raise UsageError(f"gravity must have 3 components, got {len(g)}")
    cc = find_compiler(compiler)
    explicit = cache_dir is not None
    where = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    flags = tuple(default_cflags(cc) if cflags is None else cflags)
    memo = (robot, tuple(chosen), prefix, g, end_frame, cc, flags, str(where))
    with _lock:
        hit = _loaded.get(memo)
        if hit is not None and hit.path.is_file():
            return hit
        gen = generate_sources(robot, chosen, prefix=prefix, gravity=g, end_frame=end_frame)
        # what is compiled (gen.files() would also serialise the IR, which the library does not need)
        files = {f"include/{gen.header_name}": gen.header}
        files.update({f"src/{fn.name}.c": fn.source for fn in gen.functions.values()})
        files["src/exsce_batch.c"] = batch_source(gen)
        files.update({f"src/{name}": text for name, text in lane_sources(gen).items()})
        try:
            built = _build(files, gen.prefix, cc, flags, cflags is None, where)
        except CacheFolderError:
            if explicit or os.name != "posix":
                raise
            # the default cache cannot be written (read-only home): a private temporary one
            built = _build(files, gen.prefix, cc, flags, cflags is None, _private_temp_cache())
        infos = {
            kind: SolverInfo(
                kind,
                fn.name,
                tuple(p for p in fn.algorithm.ports if p.direction == "in"),
                tuple(p for p in fn.algorithm.ports if p.direction == "out"),
            )
            for kind, fn in gen.functions.items()
        }
        needs_end = any(k in ("fpk", "jacobian") for k in chosen)
        lib = SolverLibrary(
            built.path,
            built.key,
            built.compiled,
            gen.prefix,
            infos,
            tuple(j.name for j in robot.movable_joints()),
            tuple(b.name for b in robot.bodies[1:]),
            (end_frame or default_end_frame(robot)) if needs_end else end_frame,
            g,
            robot.nq,
            robot.nv,
        )
        _loaded[memo] = lib
        return lib
