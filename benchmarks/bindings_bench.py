"""Benchmark: a 10 000-state batch RNE on the Gen3 through the Python bindings (``exsce.compile``),
against a Python loop over ``pin.rnea`` and against Pinocchio's C++ ``rnea``, in one run.

Usage (from the repository root)::

    python benchmarks/bindings_bench.py [--states 10000] [--rounds 15] [--no-pinocchio-cpp] [--eigen DIR] [--keep DIR]

The model is the embedded Gen3 (JSON-LD). The bindings are built with their default flags
(``-O2``) into a fresh cache (the build time and a cache hit are reported too), and once
more with ``cflags=["-O3"]``. The Pinocchio
C++ figure comes from the harness of ``bench.py`` (same model construction, ``-O3``), run with
``--states`` calls per round: it cycles 1024 inputs, so its inputs stay in cache while the
batch reads 10 000 distinct states. Compiling it takes about two minutes; ``--keep DIR``
keeps (and reuses) the build folder. Every figure is the median of ``--rounds`` rounds.
"""

from __future__ import annotations

import argparse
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

import exsce  # noqa: E402
from exsce.model import load_default_model  # noqa: E402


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


def pinocchio_cpp(model, states: int, rounds: int, work: Path, eigen: Path | None) -> float | None:
    """ns per rnea call of bench.py's Pinocchio C++ harness, or None when headers are missing."""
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
    return next(float(ln.split()[1]) for ln in out.splitlines() if ln.startswith("rne "))


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--states", type=int, default=10_000)
    ap.add_argument("--rounds", type=int, default=15)
    ap.add_argument("--no-pinocchio-cpp", action="store_true")
    ap.add_argument("--eigen", type=Path, help="folder containing Eigen/ (default: from the cmeel-eigen wheel)")
    ap.add_argument("--keep", type=Path, help="keep (and reuse) the build folder here")
    args = ap.parse_args()
    work = Path(tempfile.mkdtemp(prefix="exsce-bindings-bench-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    model = load_default_model()
    n, states = model.dof, args.states

    cache = Path(tempfile.mkdtemp(prefix="cache-", dir=work))
    t0 = time.perf_counter()
    lib = exsce.compile(model, ["rne"], cache_dir=cache)
    t_build = time.perf_counter() - t0
    from exsce import bindings

    bindings._loaded.clear()  # forget the loaded library: the next call goes to the disk cache
    t0 = time.perf_counter()
    again = exsce.compile(model, ["rne"], cache_dir=cache)
    t_hit = time.perf_counter() - t0
    assert lib.compiled and not again.compiled

    rng = np.random.default_rng(0)
    q = rng.uniform(-np.pi, np.pi, size=(states, n))
    qd, qdd = rng.uniform(-1.0, 1.0, size=(2, states, n))
    t_batch = median_time(lambda: lib.rne(q, qd, qdd), args.rounds)
    lib_o3 = exsce.compile(model, ["rne"], cache_dir=cache, cflags=["-O3"])
    t_batch_o3 = median_time(lambda: lib_o3.rne(q, qd, qdd), args.rounds)
    t_single = median_time(lambda: [lib.rne(q[k], qd[k], qdd[k]) for k in range(states)], max(3, args.rounds // 5))

    import pinocchio as pin

    from exsce.model.urdf_writer import model_to_urdf

    pm = pin.buildModelFromXML(model_to_urdf(model, continuous_as_revolute=True))
    pd = pm.createData()
    t_pin_py = median_time(
        lambda: [pin.rnea(pm, pd, q[k], qd[k], qdd[k]) for k in range(states)], max(3, args.rounds // 5)
    )
    ref = np.array([pin.rnea(pm, pd, q[k], qd[k], qdd[k]) for k in range(states)])
    err = float(np.max(np.abs(lib.rne(q, qd, qdd) - ref)))

    ns_cpp = None if args.no_pinocchio_cpp else pinocchio_cpp(model, states, args.rounds, work, args.eigen)

    per = 1e9 / states
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}, numpy {np.__version__}, pin {pin.__version__}"
    )
    print(f"model: {model.name} ({n} dof, embedded), {states} states, median of {args.rounds} rounds")
    print(f"bindings build (rne, -O2): {t_build:.2f} s; cache hit: {t_hit * 1e3:.0f} ms")
    print(f"check: bindings vs pin.rnea over all states: max difference {err:.2e}")
    print(f"  bindings, one batch call      {t_batch * 1e3:9.3f} ms  {t_batch * per:8.1f} ns/state")
    print(f"  bindings -O3, one batch call  {t_batch_o3 * 1e3:9.3f} ms  {t_batch_o3 * per:8.1f} ns/state")
    print(f"  bindings, a call per state    {t_single * 1e3:9.3f} ms  {t_single * per:8.1f} ns/state")
    print(f"  Python loop over pin.rnea     {t_pin_py * 1e3:9.3f} ms  {t_pin_py * per:8.1f} ns/state")
    if ns_cpp is not None:
        print(f"  Pinocchio C++ rnea (bench.py) {ns_cpp * states * 1e-6:9.3f} ms  {ns_cpp:8.1f} ns/state")
    print("ratios (time of the bindings batch / time of the other):")
    print(f"  vs Python loop over pin.rnea: {t_batch / t_pin_py:.4f} ({t_pin_py / t_batch:.0f}x faster)")
    print(f"  vs bindings call per state:   {t_batch / t_single:.4f}")
    if ns_cpp is not None:
        print(
            f"  vs Pinocchio C++:             {t_batch * per / ns_cpp:.3f} (-O3 build: {t_batch_o3 * per / ns_cpp:.3f})"
        )
    print(f"build folder: {work}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
