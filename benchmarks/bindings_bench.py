"""Benchmark: 10 000-state batches of RNE, ABA and CRBA on the Gen3 through the Python bindings
(``exsce.compile``), against the same batches as a loop of one-state calls in C (the batch wrappers
before the lane functions), a Python loop over ``pin.rnea``/``pin.aba``/``pin.crba`` and Pinocchio's
C++, in one run.

Usage (from the repository root)::

    python benchmarks/bindings_bench.py [--states 10000] [--rounds 15] [--no-pinocchio-cpp] [--no-native]
                                        [--eigen DIR] [--keep DIR]

The model is the embedded Gen3 (JSON-LD). The bindings are built with their portable flags
(``cflags=PORTABLE_CFLAGS``, ``-O2``: SSE2 on x86-64, what ``EXSCE_BINDINGS_NATIVE=0`` gives) into a fresh
cache (the build time and a cache hit are reported too), and with the default flags (``-O3 -march=native
-ffp-contract=off`` where the compiler takes them: this CPU's vector width) unless ``--no-native``; each
batch is timed on 1 and 2 threads (``threads=``). The loop of one-state calls is
the library with its lane functions left out (``-O2``, one thread): the batch wrappers as they were
before issue 25 item 3, with the outputs as new ``np.empty`` arrays as now. The cases are timed
interleaved, round by round, so that the ratios come from the same moments of a shared machine. The
Pinocchio C++ figures come from the harness of ``bench.py`` (same model construction, ``-O3``), run
with ``--states`` calls per round: it cycles 1024 inputs, so its inputs stay in cache while the batch
reads 10 000 distinct states. Compiling it takes about two minutes; ``--keep DIR`` keeps (and
reuses) the build folder. Every figure is the median of ``--rounds`` rounds (a fifth of them for the
Python loops).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "gen"))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench  # noqa: E402  (the Pinocchio C++ harness)
import numpy as np  # noqa: E402
from pick_bench import cpu as cpu_name  # noqa: E402  (the CPU's model name)

import exsce  # noqa: E402
from exsce import bindings  # noqa: E402
from exsce.bindings import build, wrappers  # noqa: E402
from exsce.bindings.build import find_compiler  # noqa: E402
from exsce.model import load_default_model  # noqa: E402

SOLVERS = ("rne", "aba", "crba")


def median_time(fn, rounds: int) -> float:
    times = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def cmeel_prefixes() -> list[Path]:
    """cmeel.prefix folders: this environment's and the one the pinocchio module lives in."""
    out = [Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"]
    try:
        import pinocchio

        for parent in Path(pinocchio.__file__).resolve().parents:
            if parent.name == "cmeel.prefix":
                out.append(parent)
                break
    except ImportError:
        pass
    return out


def pinocchio_cpp(model, states: int, rounds: int, work: Path, eigen: Path | None) -> dict[str, float] | None:
    """ns per call of bench.py's Pinocchio C++ harness (rne, aba, crba), or None when headers are missing."""
    prefixes = cmeel_prefixes()
    pin_prefix = next((p for p in prefixes if (p / "include" / "pinocchio").exists()), None)
    if eigen is None:
        eigen = next(
            (p / "include" / "eigen3" for p in prefixes if (p / "include" / "eigen3" / "Eigen").exists()), None
        )
    if pin_prefix is None or eigen is None:
        print("Pinocchio C++ headers or Eigen not found: no C++ figure (pip install cmeel-eigen)")
        return None
    exe = work / "bench_pinocchio"
    if not exe.exists():
        subst = {
            "@DOF@": str(model.dof),
            "@LCG@": bench.LCG,
            "@GRAVITY@": "0.0, 0.0, -9.81",
            "@BUILD@": bench.pinocchio_build_code(model),
        }
        cpp = bench.CPP_HARNESS
        for k, v in subst.items():
            cpp = cpp.replace(k, v)
        (work / "bench_pinocchio.cpp").write_text(cpp)
        print("compiling the Pinocchio C++ harness of bench.py (about 2 minutes)...", flush=True)
        bench.run(
            [
                "g++",
                "-std=c++17",
                "-O3",
                "-DNDEBUG",
                "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
                "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
                "-I",
                str(pin_prefix / "include"),
                "-I",
                str(eigen),
                str(work / "bench_pinocchio.cpp"),
                "-o",
                str(exe),
                f"-L{pin_prefix / 'lib'}",
                f"-Wl,-rpath,{pin_prefix / 'lib'}",
            ]
        )
    out = subprocess.run([str(exe), str(states), str(rounds)], check=True, capture_output=True, text=True).stdout
    found = {ln.split()[0]: float(ln.split()[1]) for ln in out.splitlines() if ln.split()[0] in SOLVERS}
    return found


def loop_library(model, cache: Path):
    """The library whose batch wrappers call the one-state function once per state (no lane functions):
    the wrappers before issue 25 item 3."""
    keep = (wrappers.has_lanes, bindings.lane_sources)
    wrappers.has_lanes = lambda fn, width=0: False
    bindings.lane_sources = lambda gen: {}
    try:
        bindings._loaded.clear()
        return exsce.compile(model, SOLVERS, cache_dir=cache)
    finally:
        wrappers.has_lanes, bindings.lane_sources = keep
        bindings._loaded.clear()


def march_native(cc) -> str:
    """What the compiler makes of ``-march=native`` on this machine (gcc: ``-march=<cpu>``; clang:
    ``-target-cpu <cpu>``), from its driver's ``-###``."""
    words = build.native_target(cc.path, ("-march=native",)).replace('"', " ").split()
    for k, w in enumerate(words):
        if w.startswith("-march=") and w != "-march=native":
            return w
        if w == "-target-cpu" and k + 1 < len(words):
            return f"-target-cpu {words[k + 1]}"
    return "?"


def uptime() -> str:
    try:
        return " ".join(Path("/proc/loadavg").read_text().split()[:3])
    except OSError:
        return "?"


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--no-pinocchio-cpp", action="store_true")
    ap.add_argument("--no-native", action="store_true", help="do not build and time the default (native) flags")
    ap.add_argument("--eigen", type=Path, help="folder containing Eigen/ (default: from the cmeel-eigen wheel)")
    ap.add_argument("--keep", type=Path, help="keep (and reuse) the build folder here")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="exsce-bindings-bench-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    model = load_default_model()
    n, states = model.dof, args.states
    load_before = uptime()

    cache = Path(tempfile.mkdtemp(prefix="cache-", dir=work))
    portable = bindings.PORTABLE_CFLAGS
    t0 = time.perf_counter()
    lib = exsce.compile(model, SOLVERS, cache_dir=cache, cflags=portable)
    t_build = time.perf_counter() - t0
    bindings._loaded.clear()  # forget the loaded library: the next call goes to the disk cache
    t0 = time.perf_counter()
    again = exsce.compile(model, SOLVERS, cache_dir=cache, cflags=portable)
    t_hit = time.perf_counter() - t0
    assert lib.compiled and not again.compiled
    loop = loop_library(model, cache)
    libs = {" ".join(portable): lib}
    native_flags = "-"
    if not args.no_native:
        t0 = time.perf_counter()
        native = exsce.compile(model, SOLVERS, cache_dir=cache)  # the default flags
        t_native = time.perf_counter() - t0
        flags = json.loads((native.path.parent / "build.json").read_text())["flags"]
        native_flags = " ".join(f for f in flags if f not in build.BASE_FLAGS)
        libs["default (native)"] = native

    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(states, n))
    qd, qdd = rng.uniform(-1.0, 1.0, size=(2, states, n))
    inputs = {"rne": (q, qd, qdd), "aba": (q, qd, qdd), "crba": (q,)}

    import pinocchio as pin

    from exsce.model.urdf_writer import model_to_urdf

    pm = pin.buildModelFromXML(model_to_urdf(model, continuous_as_revolute=True))
    pd = pm.createData()
    pin_fns = {
        "rne": lambda k: pin.rnea(pm, pd, q[k], qd[k], qdd[k]),
        "aba": lambda k: pin.aba(pm, pd, q[k], qd[k], qdd[k]),
        "crba": lambda k: pin.crba(pm, pd, q[k]),
    }

    # the cases, timed interleaved round by round
    cases: dict[tuple[str, str], object] = {}
    for s in SOLVERS:
        x = inputs[s]
        cases[(s, "loop of one-state calls (before)")] = lambda s=s, x=x: loop.call(s, *x, threads=1)
        for flags, one in libs.items():
            for threads in (1, 2):
                label = f"lanes {flags}, {threads} thread{'s' if threads > 1 else ''}"
                cases[(s, label)] = lambda s=s, x=x, one=one, t=threads: one.call(s, *x, threads=t)
    times: dict[tuple[str, str], list[float]] = {k: [] for k in cases}
    cpu: dict[tuple[str, str], list[float]] = {k: [] for k in cases}
    for _ in range(args.rounds):
        for key, fn in cases.items():
            c0, t0 = time.process_time(), time.perf_counter()
            fn()  # type: ignore[operator]
            times[key].append(time.perf_counter() - t0)
            cpu[key].append(time.process_time() - c0)
    for _ in range(max(3, args.rounds // 5)):
        for s, f in pin_fns.items():
            t0 = time.perf_counter()
            for k in range(states):
                f(k)
            times.setdefault((s, "Python loop over pin"), []).append(time.perf_counter() - t0)

    # checks: the lanes give the bits of the one-state loop (same flags), and Pinocchio's values
    checks = []
    for s in SOLVERS:
        b = loop.call(s, *inputs[s], threads=1)[0]
        ref = np.array([pin_fns[s](k) for k in range(states)])
        if s == "crba":  # Pinocchio fills the upper triangle
            ref = np.triu(ref) + np.swapaxes(np.triu(ref, 1), -1, -2)
        for flags, one in libs.items():
            a = one.call(s, *inputs[s], threads=2)[0]
            checks.append(
                f"{s} ({flags}): lanes == one-state loop (-O2) bit for bit: {np.array_equal(a, b)}; "
                f"max |lanes - Pinocchio| {float(np.max(np.abs(a - ref))):.1e}"
            )

    cpp = None if args.no_pinocchio_cpp else pinocchio_cpp(model, states, args.rounds, work, args.eigen)

    per = 1e9 / states
    print(
        f"machine: {cpu_name()}, {os.cpu_count()} cores, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}, numpy {np.__version__}, pin {pin.__version__}"
    )
    print(f"-march=native here: {march_native(find_compiler())}; default (native) flags: {native_flags}")
    print(f"load average (1, 5, 15 min): before {load_before}, after {uptime()}")
    print(f"model: {model.name} ({n} dof, embedded), {states} states, median (min) of {args.rounds} rounds;")
    print("ratios from the medians; CPU: this process's CPU time of the call (both threads), min of the rounds")
    print(f"bindings build (rne, aba, crba; -O2): {t_build:.2f} s; cache hit: {t_hit * 1e3:.0f} ms", end="")
    print(f"; default (native): {t_native:.2f} s" if not args.no_native else "")
    for line in checks:
        print(f"check: {line}")
    for s in SOLVERS:
        base = statistics.median(times[(s, "loop of one-state calls (before)")])
        t_pin = statistics.median(times[(s, "Python loop over pin")])
        print(f"{s}:{'':42s}  ms/batch (min)  ns/state  before/this  this/pin-loop  this/pin-C++  CPU ms (min)")
        rows = [
            (label, statistics.median(v), min(v), cpu.get((s, label)))
            for (solver, label), v in times.items()
            if solver == s
        ]
        if cpp is not None and s in cpp:
            rows.append(("Pinocchio C++ (bench.py harness)", cpp[s] * states * 1e-9, cpp[s] * states * 1e-9, None))
        for label, t, t_min, c in rows:
            vs_cpp = f"{t / (cpp[s] * states * 1e-9):12.3f}" if cpp is not None and s in cpp else f"{'-':>12s}"
            c_text = f"{min(c) * 1e3:12.3f}" if c else f"{'-':>12s}"
            print(
                f"  {label:42s} {t * 1e3:8.3f} ({t_min * 1e3:.3f}) {t * per:9.1f} {base / t:12.2f} {t / t_pin:14.4f}"
                f" {vs_cpp} {c_text}"
            )
    print(f"build folder: {work}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
