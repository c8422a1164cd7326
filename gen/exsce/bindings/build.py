"""Build the generated solvers as a shared library, cached by content hash.

The cache key is the SHA-256 of the generated sources (header, solvers, lane functions, batch
wrappers), the compiler (its resolved path and ``--version`` text) and the flags (with a ``native``
flag such as ``-march=native``, also what the compiler makes of it on this machine, so that a cache
shared between machines never hands one a library built for another's CPU): the same model,
solvers and compiler give the same library, in any process. A library lives in
``<cache>/<prefix>-<key[:20]>/lib<prefix>.so``; it is built in a temporary folder of the
cache and renamed into place in one step, so a folder that exists is complete, and two
processes building the same library at once both end up loading one of the two builds.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

from exsce.errors import ExsceError
from exsce.user_cache import user_cache_dir

#: flags of every build (the optimisation level comes from ``cflags``)
BASE_FLAGS = ("-std=c99", "-fPIC", "-shared")
#: the portable flags (on x86-64: SSE2, two states per vector instruction in a batch)
PORTABLE_CFLAGS = ("-O2",)
#: the default flags where the compiler takes them: the library is built on and for the machine that loads it
#: (its vector width: AVX2 four states per instruction, AVX-512 eight). With FMA available, no ``a * b + c``
#: may become one rounding, or a batch (vector code) would no longer equal its one-state calls (scalar code)
#: bit for bit: ``-ffp-contract=off``, the default of gcc's ISO C mode but not of clang (``on``), and
#: ``-fno-tree-slp-vectorize``: gcc 12's straight-line vectorizer fuses a pair ``x*a - y*b``, ``x*c + y*d``
#: into one vfmaddsub even with -ffp-contract=off (a one-joint FPK, tests/test_bindings_batch.py). The lane
#: functions are loop-vectorized, which this flag leaves on; the one-state functions lost nothing measurable.
NATIVE_CFLAGS = ("-O3", "-march=native", "-ffp-contract=off", "-fno-tree-slp-vectorize")
#: ``EXSCE_BINDINGS_NATIVE=0`` (or no, false, off): the default flags are :data:`PORTABLE_CFLAGS`
NATIVE_ENV = "EXSCE_BINDINGS_NATIVE"
#: bump when the layout of the cache or of the wrappers changes
CACHE_FORMAT = "exsce-bindings-1"
_COMPILERS = ("cc", "gcc", "clang")


class BuildError(ExsceError):
    """No C compiler, or the generated library could not be compiled or cached."""


class CacheFolderError(BuildError):
    """The cache folder cannot be created or written."""


@dataclass(frozen=True)
class Compiler:
    """A resolved C compiler: the command given, its absolute path and its ``--version`` text."""

    command: str
    path: str
    version: str


@functools.lru_cache(maxsize=8)
def _identify(path: str) -> str:
    try:
        r = subprocess.run([path, "--version"], capture_output=True, text=True, timeout=30)
    except (OSError, subprocess.SubprocessError) as e:
        raise BuildError(f"the C compiler {path} does not run: {e}") from None
    if r.returncode != 0:
        raise BuildError(f"the C compiler {path} does not run: '{path} --version' exited {r.returncode}")
    return r.stdout.strip()


def find_compiler(compiler: str | None = None) -> Compiler:
    """``compiler`` (a name on PATH or a path), else ``$CC``, else the first of cc, gcc, clang on PATH."""
    tried = [compiler] if compiler else ([os.environ["CC"]] if os.environ.get("CC") else list(_COMPILERS))
    for name in tried:
        path = shutil.which(name)
        if path is not None:
            real = os.path.realpath(path)
            return Compiler(name, real, _identify(real))
    what = f"the C compiler {tried[0]!r}" if len(tried) == 1 else f"a C compiler ({', '.join(tried)})"
    raise BuildError(
        f"exsce.compile needs {what} to build the generated solvers, and none was found on PATH; "
        "install gcc or clang, or name one with compiler=... or the CC environment variable"
    )


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/exsce/bindings``, else ``~/.cache/exsce/bindings``."""
    return user_cache_dir("bindings")


@functools.lru_cache(maxsize=8)
def _native_probe(path: str, native: tuple[str, ...]) -> subprocess.CompletedProcess[str]:
    try:
        return subprocess.run(
            [path, *native, "-###", "-E", "-x", "c", "-"],
            input="",
            capture_output=True,
            text=True,
            timeout=30,
            cwd="/",  # clang's -### names the working directory (-fdebug-compilation-dir): not part of the key
        )
    except (OSError, subprocess.SubprocessError) as e:
        raise BuildError(f"the C compiler {path} does not run: {e}") from None


def native_target(path: str, flags: tuple[str, ...]) -> str:
    """What the compiler at ``path`` expands the ``native`` ones of ``flags`` to on this machine (the
    target options its driver passes on, ``-###``; gcc and clang), "" when no flag names ``native``."""
    native = tuple(f for f in flags if f.endswith("=native"))
    if not native:
        return ""
    return _native_probe(path, native).stderr.strip()


def native_wanted() -> bool:
    """False when ``$EXSCE_BINDINGS_NATIVE`` is 0, no, false or off (any case), else True."""
    return os.environ.get(NATIVE_ENV, "").strip().lower() not in ("0", "no", "false", "off")


def default_cflags(compiler: Compiler) -> tuple[str, ...]:
    """The flags of a build that names none: :data:`NATIVE_CFLAGS` when the compiler's driver takes
    ``-march=native`` (gcc and clang on x86-64 and aarch64) and :func:`native_wanted`, else
    :data:`PORTABLE_CFLAGS`."""
    if not native_wanted():
        return PORTABLE_CFLAGS
    native = tuple(f for f in NATIVE_CFLAGS if f.endswith("=native"))
    probe = _native_probe(compiler.path, native)
    return NATIVE_CFLAGS if probe.returncode == 0 and probe.stderr.strip() else PORTABLE_CFLAGS


def compiles_with(compiler: Compiler, flags: Sequence[str]) -> bool:
    """Whether the compiler builds a one-line C99 file with ``flags`` (and :data:`BASE_FLAGS`)."""
    with tempfile.TemporaryDirectory(prefix="exsce-probe-") as tmp:
        (Path(tmp) / "probe.c").write_text("int exsce_probe(int x);\nint exsce_probe(int x) { return x + 1; }\n")
        try:
            flags_all = [*BASE_FLAGS, *flags]
            r, _ = compile_and_link(compiler.path, flags_all, ["probe.c"], "probe.so", Path(tmp), timeout=60)
        except subprocess.TimeoutExpired:
            return False
    return r.returncode == 0


def cache_key(files: Mapping[str, str], compiler: Compiler, flags: Sequence[str]) -> str:
    """SHA-256 over the format tag, the sources (by relative path), the compiler and the flags (with
    :func:`native_target` when a flag is ``...=native``)."""
    h = hashlib.sha256()
    meta = {"format": CACHE_FORMAT, "compiler": [compiler.path, compiler.version], "flags": list(flags)}
    target = native_target(compiler.path, tuple(flags))
    if target:
        meta["native"] = target
    h.update(json.dumps(meta, sort_keys=True).encode())
    for rel in sorted(files):
        h.update(b"\0file\0" + rel.encode() + b"\0" + files[rel].encode())
    return h.hexdigest()


def _link_flags() -> list[str]:
    # resolve the library's own calls to its own solvers, whatever else the process has loaded
    return ["-Wl,-Bsymbolic"] if sys.platform.startswith("linux") else []


def compile_and_link(
    cc: str,
    flags: Sequence[str],
    sources: Sequence[str],
    output: str,
    cwd: Path,
    link: Sequence[str] = (),
    timeout: float = 600.0,
) -> tuple[subprocess.CompletedProcess[str], list[list[str]]]:
    """Compile ``sources`` (paths relative to ``cwd``) into ``output`` (a shared library when ``flags``
    has ``-shared``, else a program): each source to an object file at once, one compiler per core
    (the same objects a single ``cc *.c`` call builds, in a fraction of its time on a multi-core
    machine), then one link. Returns the first failing step's result (else the link's) and the commands
    run; raises ``subprocess.TimeoutExpired`` when a step takes more than ``timeout`` seconds."""
    from concurrent.futures import ThreadPoolExecutor

    compile_flags = [f for f in flags if f != "-shared"]
    objects = [f"{src}.o" for src in sources]
    steps = [[cc, *compile_flags, "-c", src, "-o", obj] for src, obj in zip(sources, objects, strict=True)]

    def run(cmd: list[str]) -> subprocess.CompletedProcess[str]:
        return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=timeout)

    jobs = max(1, min(len(steps), os.cpu_count() or 1))
    with ThreadPoolExecutor(max_workers=jobs) as pool:
        results = list(pool.map(run, steps))
    failed = [r for r in results if r.returncode != 0]
    if failed:
        return failed[0], steps
    linking = [cc, *flags, *objects, "-o", output, *link]
    linked = run(linking)
    for obj in objects:
        (cwd / obj).unlink(missing_ok=True)
    return linked, [*steps, linking]


@dataclass(frozen=True)
class Built:
    """A library in the cache: its path, its key and whether this call compiled it."""

    path: Path
    key: str
    compiled: bool


def build_library(
    files: Mapping[str, str],
    prefix: str,
    compiler: Compiler,
    cflags: Sequence[str],
    cache_dir: Path,
) -> Built:
    """The cached library of ``files`` (relative path -> text; ``src/*.c`` are compiled, ``include/``
    is the include path), building it when absent."""
    flags = [*BASE_FLAGS, *cflags]
    key = cache_key(files, compiler, flags)
    final = cache_dir / f"{prefix}-{key[:20]}"
    lib = final / f"lib{prefix}.so"
    if lib.is_file():
        return Built(lib, key, False)
    try:
        cache_dir.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{prefix}-", dir=cache_dir))
    except OSError as e:
        raise CacheFolderError(f"{cache_dir}: cannot create the bindings cache folder: {e.strerror or e}") from None
    try:
        sources = []
        for rel, text in sorted(files.items()):
            p = tmp / rel
            p.parent.mkdir(parents=True, exist_ok=True)
            p.write_text(text)
            if rel.endswith(".c"):
                sources.append(rel)
        try:
            r, cmd = compile_and_link(
                compiler.path, [*flags, "-I", "include"], sources, lib.name, tmp, ["-lm", *_link_flags()]
            )
        except subprocess.TimeoutExpired:
            raise BuildError(f"{compiler.command}: compiling the {prefix} solvers took more than 600 s") from None
        if r.returncode != 0:
            detail = (r.stderr or r.stdout).strip().splitlines()[:20]
            raise BuildError(
                [*_problems(f"{compiler.command} failed (exit {r.returncode}) on the {prefix} solvers", detail)]
            )
        meta = {"key": key, "compiler": [compiler.path, compiler.version], "flags": flags, "commands": cmd}
        (tmp / "build.json").write_text(json.dumps(meta, indent=1, sort_keys=True) + "\n")
        try:
            os.rename(tmp, final)  # atomic; fails when another process got there first
        except OSError:
            if lib.is_file():
                return Built(lib, key, False)
            # an incomplete entry (e.g. its library deleted by hand): replace it, once
            shutil.rmtree(final, ignore_errors=True)
            try:
                os.rename(tmp, final)
            except OSError:
                if not lib.is_file():
                    raise BuildError(f"{final}: cannot move the built library into the cache") from None
                return Built(lib, key, False)
        return Built(lib, key, True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _problems(head: str, detail: list[str]):
    from exsce.errors import Problem

    yield Problem("", "", head)
    for line in detail:
        yield Problem("", "", "  " + line)
