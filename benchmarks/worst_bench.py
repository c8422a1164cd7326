# ruff: noqa: E501
"""Worst-case benchmark (issue 24): every built-in solver against Pinocchio C++ over many random models.

Usage (from the repository root)::

    python benchmarks/worst_bench.py [--sizes 10,20,30,45,60,100] [--per-size 20] [--shapes auto]
                                     [--families branches,bushy,star,pchain,floating,tree]
                                     [--quick] [--json FILE] [--work DIR] [--no-gen3]

For every size (number of joints that move, the free flyer not counted) it draws ``--per-size`` seeded
random models, cycling through the shape families below (model ``k`` of a size: family ``k mod F``,
seed ``k``), and measures each in each code shape asked exactly as ``scale_bench.py`` does
(``scale_bench.run_case``: the ``-O3 -DNDEBUG`` library, both harnesses cycling over the same inputs,
the processes of the two interleaved, the figure per solver the minimum over all rounds; every solver's
outputs on the first inputs cross-checked against Pinocchio, relative 1e-9). Pinocchio's Jacobian
is ``computeFrameJacobian(LOCAL_WORLD_ALIGNED)`` on the end frame (the last body's frame; Pinocchio
visits only that frame's support), timed twice with exsce's two entry points: ``jacobian`` (every element
of J written) against ``J.setZero(); computeFrameJacobian(...)``, ``jacobian_support`` (the support's
columns only) against ``computeFrameJacobian`` on a J zeroed once outside the loop. It prints, per solver and size, the median and the worst ratio
exsce / Pinocchio (and which model, family and shape), the shapes ``auto`` chose, the five worst cases,
the worst per family, and the CPU, compiler and flags; ``--json`` has every measurement and each
model's structure (support depth of the end frame, non-zeros of M, branch points, leaves).

Families (joint axes along x, y or z of the parent, so that Pinocchio uses its fastest joint types):

* ``branches``: 2-4 long serial branches, each from the base or from a link of an earlier branch;
* ``bushy``: each link hangs from a uniformly chosen earlier link (a random recursive tree, shallow);
* ``star``: limbs of 1-3 links off the base;
* ``pchain``: a serial chain, each joint prismatic with probability 0.4;
* ``floating``: a ``tree``-like tree on a free-flyer base (``auto`` is compact there);
* ``tree``: ``scale_bench.random_tree`` (a link continues the previous one with probability 0.6).

The embedded Gen3 (``exsce.model.api.load_model()``) is measured in the same run with the baseline
flags and with ``-march=native`` (the library and, unless ``--quick``/``--no-native-pinocchio``,
Pinocchio's harness too; that second harness is compiled once and cached like the first).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import random
import re
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "gen"))
sys.path.insert(0, str(REPO / "benchmarks"))

import scale_bench as sb  # noqa: E402
from bench import random_chain  # noqa: E402

from exsce.codegen import shape_cost  # noqa: E402
from exsce.model.index import JointType, Pose, RobotModel  # noqa: E402

#: the rows of the report: every solver and the Jacobian's support entry point (scale_bench.TIMED)
SOLVERS = sb.TIMED

SIZES = (10, 20, 30, 45, 60, 100)
QUICK_SIZES = (4, 8)
NATIVE = ("-march=native",)
TARGET = 0.5  # issue 24: worst ratio <= 0.5 for every solver at every size
GEN3_ABA_TARGET = 0.25  # issue 24: Gen3 ABA with baseline flags


# -- the shape families ---------------------------------------------------------------------------
def _link(t: sb._TreeBuilder, rnd: random.Random, k: int, parent: str, jtype: JointType = JointType.REVOLUTE) -> str:
    """Add joint ``k`` (link ``link{k}``) under ``parent``: a random quarter-turn placement, offset and inertia."""
    pos = (rnd.uniform(-0.1, 0.1), rnd.uniform(-0.1, 0.1), rnd.uniform(0.05, 0.3))
    t.add_joint(f"joint{k}", jtype, parent, f"link{k}", Pose(sb._quarter_turn(rnd), pos), sb._inertia(rnd))
    return f"link{k}"


def long_branches(n: int, seed: int) -> RobotModel:
    """2-4 serial branches of random lengths summing to ``n``; each starts at the base or at a link in
    the first half of an earlier branch."""
    rnd = random.Random(f"branches-{n}-{seed}")
    t = sb._TreeBuilder(f"branches{n}s{seed}", "base")
    count = min(n, rnd.randint(2, 4))
    cuts = sorted(rnd.sample(range(1, n), count - 1)) if count > 1 else []
    lengths = [b - a for a, b in zip([0, *cuts], [*cuts, n], strict=True)]
    branches: list[list[str]] = []
    k = 0
    for length in lengths:
        if branches and rnd.random() < 0.5:
            earlier = rnd.choice(branches)
            parent = earlier[rnd.randrange(max(1, len(earlier) // 2))]
        else:
            parent = "base"
        branch = []
        for _ in range(length):
            k += 1
            parent = _link(t, rnd, k, parent)
            branch.append(parent)
        branches.append(branch)
    return t.model()


def bushy_tree(n: int, seed: int) -> RobotModel:
    """Each new link hangs from a uniformly chosen earlier link or the base (depth about ln n)."""
    rnd = random.Random(f"bushy-{n}-{seed}")
    t = sb._TreeBuilder(f"bushy{n}s{seed}", "base")
    links = ["base"]
    for k in range(1, n + 1):
        links.append(_link(t, rnd, k, rnd.choice(links)))
    return t.model()


def star(n: int, seed: int) -> RobotModel:
    """Limbs of 1-3 links off the base."""
    rnd = random.Random(f"star-{n}-{seed}")
    t = sb._TreeBuilder(f"star{n}s{seed}", "base")
    k = 0
    while k < n:
        parent = "base"
        for _ in range(min(n - k, rnd.randint(1, 3))):
            k += 1
            parent = _link(t, rnd, k, parent)
    return t.model()


def prismatic_chain(n: int, seed: int) -> RobotModel:
    """A serial chain whose joints are prismatic with probability 0.4 (else revolute)."""
    rnd = random.Random(f"pchain-{n}-{seed}")
    t = sb._TreeBuilder(f"pchain{n}s{seed}", "base")
    parent = "base"
    for k in range(1, n + 1):
        jtype = JointType.PRISMATIC if rnd.random() < 0.4 else JointType.REVOLUTE
        parent = _link(t, rnd, k, parent, jtype)
    return t.model()


def floating_tree(n: int, seed: int) -> RobotModel:
    """A branched tree (continuation probability 0.7) on a free-flyer base of 4x the mass."""
    rnd = random.Random(f"floating-{n}-{seed}")
    t = sb._TreeBuilder(f"floating{n}s{seed}", "base", sb._inertia(rnd, 4.0))
    links = ["base"]
    for k in range(1, n + 1):
        parent = links[-1] if rnd.random() < 0.7 else rnd.choice(links)
        links.append(_link(t, rnd, k, parent))
    return t.model(floating=True)


def scale_tree(n: int, seed: int) -> RobotModel:
    """``scale_bench.random_tree`` (seed 0 is scale_bench's own treeN; the model is named treeN whatever the seed)."""
    return sb.random_tree(n, seed)


FAMILIES: dict[str, Callable[[int, int], RobotModel]] = {
    "branches": long_branches,
    "bushy": bushy_tree,
    "star": star,
    "pchain": prismatic_chain,
    "floating": floating_tree,
    "tree": scale_tree,
}


def structure(model: RobotModel) -> dict[str, int]:
    """What the cost model of ``auto`` reads off the tree (``exsce.codegen.shape_cost.structure``)."""
    return dataclasses.asdict(shape_cost.structure(model))


def draw(sizes: Sequence[int], per_size: int, families: Sequence[str]) -> list[tuple[str, int, str, int, RobotModel]]:
    """(case name, size, family, seed, model) of every model of the run."""
    out = []
    for n in sizes:
        for k in range(per_size):
            fam = families[k % len(families)]
            out.append((f"{fam}{n}s{k}", n, fam, k, FAMILIES[fam](n, k)))
    return out


def parse_models(text: str) -> list[tuple[str, int, int]]:
    """(family, size, seed) of each case name ``<family><size>s<seed>`` of a comma-separated list."""
    out = []
    for name in (x.strip() for x in text.split(",") if x.strip()):
        m = re.fullmatch(r"([a-z]+)(\d+)s(\d+)", name)
        if not m or m.group(1) not in FAMILIES:
            raise ValueError(f"{name!r} is not <family><size>s<seed> with a family of {', '.join(FAMILIES)}")
        if int(m.group(2)) < 2:
            raise ValueError(f"{name!r}: a model has at least 2 joints")
        out.append((m.group(1), int(m.group(2)), int(m.group(3))))
    if not out:
        raise ValueError("no case name given")
    return out


# -- the summary ----------------------------------------------------------------------------------
def _measured(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    return [r for r in results if "ratio" in r]


def summary(results: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per requested shape, solver and size: n, median and worst ratio, the worst case, auto's choices."""
    rows = []
    ok = _measured(results)
    for shape in dict.fromkeys(r["shape"] for r in ok):
        for s in SOLVERS:
            for n in sorted({r["size"] for r in ok}):
                cases = [r for r in ok if r["shape"] == shape and r["size"] == n]
                if not cases:
                    continue
                worst = max(cases, key=lambda r: r["ratio"][s])
                chosen: dict[str, int] = {}
                for r in cases:
                    chosen[r["solver_shapes"][s]] = chosen.get(r["solver_shapes"][s], 0) + 1
                rows.append(
                    {
                        "shape": shape,
                        "solver": s,
                        "size": n,
                        "models": len(cases),
                        "median": statistics.median(r["ratio"][s] for r in cases),
                        "worst": worst["ratio"][s],
                        "worst_model": worst["model"],
                        "worst_family": worst["family"],
                        "worst_shape": worst["solver_shapes"][s],
                        "chosen": dict(sorted(chosen.items())),
                    }
                )
    return rows


def _mark(x: float) -> str:
    return "✓" if x <= TARGET else "✗"


def summary_table(rows: Sequence[dict[str, Any]]) -> str:
    """Solver x size: "median / worst" with the worst case's model and shape, and auto's choices."""
    head = ["shape", "solver", "size", "models", "median", "worst", "worst model (family, shape)", "shapes chosen"]
    lines = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for w in rows:
        chosen = ", ".join(f"{k} {v}" for k, v in w["chosen"].items())
        lines.append(
            f"| {w['shape']} | {w['solver']} | {w['size']} | {w['models']} | {w['median']:.2f} | "
            f"{w['worst']:.2f} {_mark(w['worst'])} | {w['worst_model']} ({w['worst_family']}, {w['worst_shape']}) | {chosen} |"
        )
    return "\n".join(lines)


def grid_table(rows: Sequence[dict[str, Any]]) -> str:
    """Compact view, one line per solver: "median / worst" per size (per requested shape)."""
    sizes = sorted({w["size"] for w in rows})
    lines = []
    for shape in dict.fromkeys(w["shape"] for w in rows):
        lines += [f"| {shape} | " + " | ".join(f"{n} j" for n in sizes) + " |", "|" + "---|" * (len(sizes) + 1)]
        for s in SOLVERS:
            by = {w["size"]: w for w in rows if w["shape"] == shape and w["solver"] == s}
            cells = [
                f"{by[n]['median']:.2f} / {by[n]['worst']:.2f} {_mark(by[n]['worst'])}" if n in by else ""
                for n in sizes
            ]
            lines.append(f"| {s} | " + " | ".join(cells) + " |")
        lines.append("")
    return "\n".join(lines).rstrip()


def worst_cases(results: Sequence[dict[str, Any]], count: int = 5) -> list[dict[str, Any]]:
    cases = [
        {
            "solver": s,
            "size": r["size"],
            "model": r["model"],
            "family": r["family"],
            "request": r["shape"],
            "shape": r["solver_shapes"][s],
            "ratio": r["ratio"][s],
            "exsce_ns": r["exsce_ns"][s]["min"],
            "pinocchio_ns": r["pinocchio_ns"][s]["min"],
        }
        for r in _measured(results)
        for s in SOLVERS
    ]
    return sorted(cases, key=lambda c: -c["ratio"])[:count]


def family_table(results: Sequence[dict[str, Any]]) -> str:
    """Worst ratio per solver and family (every size and shape)."""
    ok = _measured(results)
    fams = list(dict.fromkeys(r["family"] for r in ok))
    lines = ["| solver | " + " | ".join(fams) + " |", "|" + "---|" * (len(fams) + 1)]
    for s in SOLVERS:
        cells = [f"{max(r['ratio'][s] for r in ok if r['family'] == f):.2f}" for f in fams]
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def check_failures(results: Sequence[dict[str, Any]]) -> list[str]:
    """Every solver of every measured case whose outputs differ from Pinocchio's beyond 1e-9 (relative),
    and every case that did not build or run."""
    out = []
    for r in results:
        if "error" in r:
            if not r["error"].startswith("skipped"):
                out.append(f"{r['model']} / {r['shape']}: {r['error']}")
            continue
        for s, c in r["check"].items():
            if not c["relative"] <= sb.CHECK_TOLERANCE:
                out.append(f"{r['model']} / {r['shape']}: {s} differs from Pinocchio by {c['relative']:.2e} (relative)")
    return out


def gen3_table(gen3: Sequence[dict[str, Any]]) -> str:
    lines = ["| Gen3 | " + " | ".join(SOLVERS) + " |", "|" + "---|" * (len(SOLVERS) + 1)]
    for r in gen3:
        if "ratio" not in r:
            lines.append(f"| {r['label']} | {r.get('error', '?')} |")
            continue
        cells = [
            f"{r['ratio'][s]:.2f} ({r['exsce_ns'][s]['min']:.0f}/{r['pinocchio_ns'][s]['min']:.0f})" for s in SOLVERS
        ]
        lines.append(f"| {r['label']} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def cpu_details() -> dict[str, Any]:
    """The CPU's family/model numbers, its vector extensions and what gcc's -march=native resolves to."""
    out: dict[str, Any] = {}
    try:
        lines = Path("/proc/cpuinfo").read_text().splitlines()
    except OSError:
        lines = []
    fields = {k.strip(): v.strip() for k, _, v in (ln.partition(":") for ln in lines[:40]) if k.strip()}
    out["cpu_family_model"] = (
        f"{fields.get('vendor_id', '?')} family {fields.get('cpu family', '?')} model {fields.get('model', '?')}"
    )
    flags = set(fields.get("flags", "").split())
    out["isa"] = [f for f in ("sse4_2", "avx", "avx2", "fma", "avx512f") if f in flags]
    native = subprocess.run(
        ["gcc", "-march=native", "-Q", "--help=target"], capture_output=True, text=True, check=False
    ).stdout
    out["march_native"] = next((ln.split()[-1] for ln in native.splitlines() if ln.strip().startswith("-march=")), "?")
    return out


# -- the run --------------------------------------------------------------------------------------
def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--sizes",
        help=f"comma-separated joint counts (default {','.join(map(str, SIZES))}; --quick {','.join(map(str, QUICK_SIZES))})",
    )
    ap.add_argument("--per-size", type=int, help="random models per size (default 20; --quick 6)")
    ap.add_argument("--families", default=",".join(FAMILIES), help="comma-separated shape families")
    ap.add_argument(
        "--models",
        help="comma-separated case names <family><size>s<seed> (e.g. tree20s11,star100s14: a run's worst cases "
        "again, the same models); replaces --sizes/--per-size/--families",
    )
    ap.add_argument("--shapes", "--shape", default="auto", help="comma-separated: auto, unrolled, compact")
    ap.add_argument(
        "--quick", action="store_true", help="small sizes, one model per family, short rounds (a smoke test)"
    )
    sb.add_measurement_args(ap, ("10; --quick 3", "2; --quick 0.3", "3; --quick 1"), 45)
    ap.add_argument("--no-gen3", action="store_true", help="do not measure the embedded Gen3")
    ap.add_argument(
        "--native-pinocchio",
        action=argparse.BooleanOptionalAction,
        default=None,
        help="Gen3 -march=native row: Pinocchio's harness also -march=native (default: yes; --quick: no)",
    )
    ap.add_argument("--json", type=Path, help="every measurement (default: <work>/worst_bench.json)")
    args = ap.parse_args(argv)
    defaults = (
        {"rounds": 3, "round_ms": 0.3, "reps": 1, "per_size": len(FAMILIES), "native_pinocchio": False}
        if args.quick
        else {"rounds": 10, "round_ms": 2.0, "reps": 3, "per_size": 20, "native_pinocchio": True}
    )
    for k, v in defaults.items():
        if getattr(args, k) is None:
            setattr(args, k, v)
    try:
        args.size_list = [
            int(x) for x in (args.sizes or ",".join(map(str, QUICK_SIZES if args.quick else SIZES))).split(",") if x
        ]
    except ValueError:
        ap.error(f"--sizes: not a comma-separated list of integers: {args.sizes!r}")
    args.family_list = [f for f in args.families.split(",") if f]
    args.shape_list = [s for s in args.shapes.split(",") if s]
    if not args.size_list or min(args.size_list) < 2:
        ap.error("--sizes: every size must be at least 2 joints")
    if args.per_size < 1:
        ap.error("--per-size must be at least 1")
    if not args.family_list or any(f not in FAMILIES for f in args.family_list):
        ap.error(f"--families: choose from {', '.join(FAMILIES)}")
    if not args.shape_list or any(s not in ("auto", "unrolled", "compact") for s in args.shape_list):
        ap.error("--shapes: choose from auto, unrolled, compact")
    if args.inputs < 1 or args.inputs & (args.inputs - 1):
        ap.error("--inputs must be a power of two")
    try:
        args.model_list = parse_models(args.models) if args.models else None
    except ValueError as exc:
        ap.error(f"--models: {exc}")
    if args.cache is None:
        args.cache = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "exsce" / "scale-bench"
    return args


def run_models(args: argparse.Namespace, pin_exe: Path, work: Path) -> list[dict[str, Any]]:
    """Every drawn model in every requested shape, in order (size, model, shape)."""
    models = (
        [(f"{fam}{n}s{seed}", n, fam, seed, FAMILIES[fam](n, seed)) for fam, n, seed in args.model_list]
        if args.model_list
        else draw(args.size_list, args.per_size, args.family_list)
    )
    results = []
    for i, (name, n, fam, seed, model) in enumerate(models):
        for shape in args.shape_list:
            print(f"[{i + 1}/{len(models)}] {name} / {shape} ...", file=sys.stderr, flush=True)
            if shape == "unrolled" and model.is_floating:
                r: dict[str, Any] = {
                    "model": name,
                    "shape": shape,
                    "error": "skipped: no unrolled shape for a floating base",
                }
            else:
                r = sb.run_case(name, model, shape, args, pin_exe, work, build_o2=False)
            r.update(size=n, family=fam, seed=seed, structure=structure(model))
            results.append(r)
            print(f"  {r.get('error') or 'done'}", file=sys.stderr, flush=True)
    return results


def run_gen3(args: argparse.Namespace, pin_exe: Path, pin_native: Path | None, work: Path) -> list[dict[str, Any]]:
    """The embedded Gen3 in auto: baseline flags, then -march=native (library; Pinocchio too if given)."""
    from exsce.model.api import load_model

    model = load_model().model
    out = []
    for label, flags, pin in (
        ("-O3", sb.SPEED_FLAGS, pin_exe),
        (
            "-O3 -march=native" + ("" if pin_native else " (exsce only; Pinocchio -O3)"),
            (*sb.SPEED_FLAGS, *NATIVE),
            pin_native or pin_exe,
        ),
    ):
        print(f"gen3 / auto / {label} ...", file=sys.stderr, flush=True)
        tag = "gen3-native" if NATIVE[0] in flags else "gen3"
        r = sb.run_case(tag, model, "auto", args, pin, work, speed_flags=flags, build_o2=False)
        r.update(label=label, flags=[*sb.C_FLAGS, *flags], pinocchio_native=pin is pin_native)
        out.append(r)
    return out


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    work = args.work or Path(tempfile.mkdtemp(prefix="exsce-worst-"))
    work.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    pin_exe, pin_s = sb.pinocchio_harness(args.cache, args.eigen)
    pin_native, native_s = None, 0.0
    if not args.no_gen3 and args.native_pinocchio:
        pin_native, native_s = sb.pinocchio_harness(args.cache, args.eigen, (*sb.SPEED_FLAGS, *NATIVE))
    sb.generate(random_chain(2), "auto")  # imports and template loading, not counted
    results = run_models(args, pin_exe, work)
    gen3 = [] if args.no_gen3 else run_gen3(args, pin_exe, pin_native, work)
    info = sb.machine()
    import pinocchio

    info["pinocchio"] = pinocchio.__version__
    info["gxx"] = sb._version(["g++", "--version"])
    info.update(cpu_details())
    loads = [r["load_average_before"][0] for r in [*results, *gen3] if "load_average_before" in r]
    rows = summary(results)
    worst = worst_cases(results)
    failures = check_failures([*results, *gen3])
    report = {
        "machine": info,
        "protocol": {
            "sizes": args.size_list,
            "per_size": args.per_size,
            "families": args.family_list,
            "shapes": args.shape_list,
            "rounds": args.rounds,
            "round_ms": args.round_ms,
            "reps": args.reps,
            "inputs": args.inputs,
            "figure": "per solver and case: exsce min / Pinocchio min over all rounds of all interleaved repetitions",
            "exsce_flags": [*sb.C_FLAGS, *sb.SPEED_FLAGS],
            "pinocchio_flags": ["-std=c++17", *sb.SPEED_FLAGS],
            "pinocchio_harness_compile_s": pin_s + native_s,
            "wall_s": time.perf_counter() - t0,
        },
        "summary": rows,
        "worst": worst,
        "check_failures": failures,
        "results": results,
        "gen3": gen3,
    }
    out = args.json or work / "worst_bench.json"
    out.write_text(json.dumps(report, indent=1, default=str) + "\n")
    print(
        f"machine: {info['cpu']}, {info['cores']} cores, {info['system']}; {info['gcc']}; Pinocchio {info['pinocchio']} "
        f"(C++, {info['gxx']}); 1-min load average before the cases {min(loads):.2f}-{max(loads):.2f}"
    )
    print(f"cpu: {info['cpu_family_model']}, {' '.join(info['isa'])}; gcc -march=native = {info['march_native']}")
    print(
        f"flags: exsce {' '.join(report['protocol']['exsce_flags'])}; Pinocchio {' '.join(report['protocol']['pinocchio_flags'])}"
    )
    print(
        f"run: sizes {','.join(map(str, args.size_list))} x {args.per_size} models ({', '.join(args.family_list)}), "
        f"shapes {','.join(args.shape_list)}; min of {args.reps} interleaved repetitions x {args.rounds} rounds "
        f"(>= {args.round_ms:g} ms); {len(_measured(results))} cases measured in {report['protocol']['wall_s']:.0f} s\n"
    )
    print("ratio exsce / Pinocchio C++, median / worst over the models of a size (target: worst <= 0.5):\n")
    print(grid_table(rows))
    print("\nper solver and size: the worst case, the shapes the request resolved to (models per shape):\n")
    print(summary_table(rows))
    print("\nthe 5 worst cases:\n")
    for c in worst:
        print(
            f"  {c['solver']:9} {c['size']:4} j  {c['model']:18} {c['family']:9} {c['request']}->{c['shape']:9} "
            f"{c['ratio']:.2f} ({c['exsce_ns']:.0f} / {c['pinocchio_ns']:.0f} ns)"
        )
    print("\nworst ratio per family (every size):\n")
    print(family_table(results) if _measured(results) else "(nothing measured)")
    if gen3:
        print("\nGen3 (embedded, auto): ratio (exsce ns / Pinocchio ns):\n")
        print(gen3_table(gen3))
    if failures:
        print(f"\n!!! CROSS-CHECK / BUILD FAILURES ({len(failures)}) !!!")
        for f in failures:
            print(f"!!! {f}")
    else:
        print(
            f"\ncross-check: every solver of every measured model agrees with Pinocchio (relative <= {sb.CHECK_TOLERANCE:g})"
        )
    print(f"\nraw numbers: {out}")
    return 1 if failures else 0


if __name__ == "__main__":
    raise SystemExit(main())
