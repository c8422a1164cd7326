"""A/B in one process: another checkout's batch wrappers and default flags beside this one's, on 10 000-state
batches of RNE, ABA and CRBA of the embedded Gen3, interleaved round by round (separate benchmark processes
minutes apart on a shared machine differ by more than a change to the wrappers).

Usage (from the repository root)::

    git archive <base> gen/exsce/bindings/wrappers.py | tar -x -C /tmp/base
    python benchmarks/bindings_ab.py /tmp/base/gen/exsce/bindings/wrappers.py [--rounds 150]
        [--base-flags "-O3 -march=native"]

Cases: the loop of one-state calls (the library without lane functions, ``-O2``), the base wrappers at ``-O2``
and at ``--base-flags``, this checkout's at ``PORTABLE_CFLAGS`` and at its default flags, each lane case on 1
and 2 threads (the base with ``--base-chunks`` chunks per thread, this checkout with its own). Prints the wall
median and best, the CPU time of the call (best of the rounds), the ratios to the loop and whether each
batch equals the loop bit for bit.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "gen"))

import numpy as np

import exsce
from exsce import bindings
from exsce.bindings import library, wrappers
from exsce.model import load_default_model

SOLVERS = ("rne", "aba", "crba")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("base_wrappers", type=Path, help="the base checkout's gen/exsce/bindings/wrappers.py")
    ap.add_argument("--rounds", type=int, default=150)
    ap.add_argument("--base-flags", default="-O3 -march=native")
    ap.add_argument("--base-chunks", type=int, default=4)
    args = ap.parse_args()
    spec = importlib.util.spec_from_file_location("base_wrappers", args.base_wrappers)
    assert spec is not None and spec.loader is not None
    base = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(base)
    model = load_default_model()
    cache = Path(tempfile.mkdtemp(prefix="exsce-bindings-ab-"))
    own_chunks = library.CHUNKS_PER_THREAD

    def build(flags, batch=None, lanes=True):
        keep = (wrappers.has_lanes, bindings.lane_sources, bindings.batch_source)
        if not lanes:
            wrappers.has_lanes = lambda fn, width=0: False
            bindings.lane_sources = lambda gen: {}
        if batch is not None:
            bindings.batch_source = batch
        try:
            bindings._loaded.clear()
            return exsce.compile(model, SOLVERS, cache_dir=cache, cflags=flags)
        finally:
            wrappers.has_lanes, bindings.lane_sources, bindings.batch_source = keep
            bindings._loaded.clear()

    libs = {
        "loop of one-state calls -O2": (build(["-O2"], lanes=False), None),
        "base lanes -O2": (build(["-O2"], base.batch_source), args.base_chunks),
        f"base lanes {args.base_flags}": (build(args.base_flags.split(), base.batch_source), args.base_chunks),
        "this lanes -O2": (build(list(bindings.PORTABLE_CFLAGS)), own_chunks),
        "this lanes default flags": (build(None), own_chunks),
    }
    rng = np.random.default_rng(0)
    n = 10_000
    q = rng.uniform(-np.pi, np.pi, (n, model.dof))
    qd, qdd = rng.uniform(-1.0, 1.0, (2, n, model.dof))
    inputs = {"rne": (q, qd, qdd), "aba": (q, qd, qdd), "crba": (q,)}
    cases = [(k, t) for k, (_, c) in libs.items() for t in ((1,) if c is None else (1, 2))]
    cpu_model = next(
        (
            ln.split(":", 1)[1].strip()
            for ln in Path("/proc/cpuinfo").read_text().splitlines()
            if ln.startswith("model name")
        ),
        "?",
    )
    load_before = " ".join(Path("/proc/loadavg").read_text().split()[:3])
    times: dict[tuple[str, str, int], list[tuple[float, float]]] = {}
    for _ in range(args.rounds):
        for s, x in inputs.items():
            for k, t in cases:
                lib, chunks = libs[k]
                if chunks is not None:
                    library.CHUNKS_PER_THREAD = chunks
                c0, t0 = time.process_time(), time.perf_counter()
                lib.call(s, *x, threads=t)
                times.setdefault((s, k, t), []).append((time.perf_counter() - t0, time.process_time() - c0))
    library.CHUNKS_PER_THREAD = own_chunks
    print(f"cpu: {cpu_model}; load average before {load_before}, after", *Path("/proc/loadavg").read_text().split()[:3])
    print(f"{n} Gen3 states, {args.rounds} rounds; ms; ratios to the loop of one-state calls (wall median, CPU best)")
    for s in SOLVERS:
        ref = libs["loop of one-state calls -O2"][0].call(s, *inputs[s], threads=1)
        loop = times[(s, "loop of one-state calls -O2", 1)]
        w0, c0 = statistics.median(a for a, _ in loop), min(b for _, b in loop)
        for (solver, k, t), v in times.items():
            if solver != s:
                continue
            w, best, c = statistics.median(a for a, _ in v), min(a for a, _ in v), min(b for _, b in v)
            same = all(
                np.array_equal(a, b) for a, b in zip(libs[k][0].call(s, *inputs[s], threads=t), ref, strict=True)
            )
            print(
                f"{s:5s} {k:34s} {t} thread{'s' if t > 1 else ' '}  wall median {w * 1e3:7.3f} best {best * 1e3:7.3f}"
                f"  CPU best {c * 1e3:7.3f}  ratio {w0 / w:5.2f} (CPU {c0 / c:5.2f})  bits {same}"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
