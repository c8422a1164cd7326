"""Fit the cost model of code shape ``auto`` (``exsce.codegen.shape_cost``) from worst_bench runs.

Usage (from the repository root)::

    python benchmarks/worst_bench.py --sizes 10,15,25 --per-size 6 --shapes unrolled,compact --no-gen3 --json a.json
    python benchmarks/fit_shape_cost.py --collect a.json b.json   # -> benchmarks/data/shape_calibration.json
    python benchmarks/fit_shape_cost.py                           # fit, print the tables and how auto fares
    python benchmarks/fit_shape_cost.py --check                   # exit 1 if shape_cost.py differs from the fit

``--collect`` keeps, of each model measured in both shapes, its structure and per solver and shape the
minimum ns of exsce and of Pinocchio (same run) and the unrolled file's ``-O3`` build seconds. The fit:
per solver and shape, predicted ns = the coefficients . the solver's features
(``shape_cost.FEATURES``), by least squares on the relative error (each row divided by its measured
time); the unrolled build seconds the same way. It then prints, over the calibration models, how often
``auto`` picks the shape measured faster, its worst slow-down against the faster shape (leave-one-out:
each model judged by a fit without it) and the worst ratio against Pinocchio of the chosen shapes, next
to the joint-count rule of before (``--old-rule``).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "gen"))

from exsce.codegen import shape_cost  # noqa: E402

DATA = HERE / "data" / "shape_calibration.json"
SOLVERS = ("fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian")


def collect(sources: list[str]) -> dict:
    """The calibration rows of worst_bench ``--json`` files (models measured in both shapes); a source
    ``FILE=SOLVER,...`` contributes those solvers only (a run made to calibrate them)."""
    rows, machines = [], []
    for source in sources:
        path, _, only = source.partition("=")
        keep = set(only.split(",")) if only else set(SOLVERS)
        run = json.loads(Path(path).read_text())
        machines.append({**run["machine"], "protocol": run["protocol"]})
        by_model: dict[str, dict] = {}
        for r in run["results"]:
            by_model.setdefault(r["model"], {})[r["shape"]] = r
        for name, shapes in sorted(by_model.items()):
            if not all("exsce_ns" in shapes.get(s, {}) for s in ("unrolled", "compact")):
                continue
            u = shapes["unrolled"]
            rows.append(
                {
                    "model": name,
                    "family": u["family"],
                    "structure": u["structure"],
                    **{
                        shape: {
                            key: {k: round(v["min"], 1) for k, v in shapes[shape][key].items() if k in keep}
                            for key in ("exsce_ns", "pinocchio_ns")
                        }
                        for shape in ("unrolled", "compact")
                    },
                    "unrolled_build_s": {
                        solver: round(v, 2)
                        for k, v in u["build_O3"]["files_s"].items()
                        for solver in keep
                        if k.endswith(f"_{solver}")
                    },
                }
            )
    return {"machines": machines, "rows": rows}


def measured(rows: list[dict], solver: str) -> list[dict]:
    """The rows that measured ``solver``."""
    return [r for r in rows if solver in r["unrolled"]["exsce_ns"]]


def _features(rows: list[dict], solver: str) -> np.ndarray:
    return np.array([shape_cost.features(shape_cost.Structure(**r["structure"]), solver) for r in rows])


def _fit(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Least squares on the relative error: minimise sum((x . c - t) / t)^2."""
    coef, *_ = np.linalg.lstsq(x / t[:, None], np.ones(len(t)), rcond=None)
    return coef


def fit(rows: list[dict], keep: np.ndarray | None = None) -> dict[str, dict[str, tuple[float, ...]]]:
    """Per solver: the run-time coefficients of each shape and the unrolled build-time coefficients
    (``keep``: a mask of the rows to fit)."""
    every = rows if keep is None else [r for r, k in zip(rows, keep, strict=True) if k]
    out: dict[str, dict[str, tuple[float, ...]]] = {}
    for s in SOLVERS:
        rows = measured(every, s)
        x = _features(rows, s)
        out[s] = {
            shape: tuple(round(float(c), 2) for c in _fit(x, np.array([r[shape]["exsce_ns"][s] for r in rows])))
            for shape in ("unrolled", "compact")
        }
        out[s]["build"] = tuple(
            round(float(c), 3) for c in _fit(x, np.array([max(r["unrolled_build_s"][s], 0.05) for r in rows]))
        )
    return out


def _tables(coef: dict[str, dict[str, tuple[float, ...]]]) -> shape_cost.Tables:
    return (
        {s: {k: coef[s][k] for k in ("unrolled", "compact")} for s in SOLVERS},
        {s: coef[s]["build"] for s in SOLVERS},
    )


def _judge(choice: np.ndarray, t: dict[str, np.ndarray], ratio: dict[str, np.ndarray]) -> tuple[float, float]:
    """The worst slow-down of the chosen shapes against the faster one, and their worst ratio vs Pinocchio."""
    chosen = np.where(choice, t["unrolled"], t["compact"])
    chosen_ratio = np.where(choice, ratio["unrolled"], ratio["compact"])
    return float(np.max(chosen / np.minimum(t["unrolled"], t["compact"]))), float(np.max(chosen_ratio))


def evaluate(rows: list[dict], old_rule: dict[str, int]) -> dict[str, dict]:
    """Per solver, how auto (each model judged by a fit without it) and the old joint-count rule fare;
    ``by_size``: the worst ratio vs Pinocchio of auto's choices per number of joints."""
    loo = [_tables(fit(rows, np.arange(len(rows)) != i)) for i in range(len(rows))]
    out = {}
    for s in SOLVERS:
        which = [i for i, r in enumerate(rows) if s in r["unrolled"]["exsce_ns"]]
        mine = [rows[i] for i in which]
        t = {shape: np.array([r[shape]["exsce_ns"][s] for r in mine]) for shape in ("unrolled", "compact")}
        ratio = {
            shape: t[shape] / np.array([r[shape]["pinocchio_ns"][s] for r in mine]) for shape in ("unrolled", "compact")
        }
        pick = np.array(
            [shape_cost.unrolled_pays(shape_cost.Structure(**rows[i]["structure"]), s, loo[i]) for i in which]
        )
        # the old rule: unrolled up to a number of joints; the CRBA up to a chain's non-zeros of M
        n = old_rule[s]
        old = np.array(
            [
                r["structure"]["mass_entries"] <= n * (n + 1) // 2 if s == "crba" else r["structure"]["dof"] <= n
                for r in mine
            ]
        )
        slow, worst = _judge(pick, t, ratio)
        old_slow, old_worst = _judge(old, t, ratio)
        chosen = np.where(pick, ratio["unrolled"], ratio["compact"])
        by_size: dict[int, float] = {}
        for r, c in zip(mine, chosen, strict=True):
            by_size[r["structure"]["dof"]] = max(by_size.get(r["structure"]["dof"], 0.0), float(c))
        out[s] = {
            "models": len(mine),
            "picks_faster": float(np.mean(pick == (t["unrolled"] < t["compact"]))),
            "worst_slowdown": slow,
            "worst_ratio": worst,
            "old_worst_slowdown": old_slow,
            "old_worst_ratio": old_worst,
            "by_size": dict(sorted(by_size.items())),
        }
    return out


def evaluation_lines(scores: dict[str, dict[str, float]]) -> list[str]:
    """The evaluation as a table."""
    lines = [
        "| solver | picks the faster shape | worst slow-down vs the faster (leave-one-out) | worst ratio vs Pinocchio "
        "| old rule: slow-down, ratio |",
        "|---|---|---|---|---|",
    ]
    for s, v in scores.items():
        lines.append(
            f"| {s} | {v['picks_faster']:.2f} | {v['worst_slowdown']:.2f} | {v['worst_ratio']:.2f} "
            f"| {v['old_worst_slowdown']:.2f}, {v['old_worst_ratio']:.2f} |"
        )
    sizes = sorted({n for v in scores.values() for n in v["by_size"]})
    lines += [
        "",
        "worst ratio vs Pinocchio of auto's choices, per number of joints:",
        "| solver | " + " | ".join(f"{n} j" for n in sizes) + " |",
        "|---|" + "---|" * len(sizes),
    ]
    for s, v in scores.items():
        cells = (f"{v['by_size'][n]:.2f}" if n in v["by_size"] else "–" for n in sizes)
        lines.append(f"| {s} | " + " | ".join(cells) + " |")
    return lines


def _same(held: dict, coef: dict) -> bool:
    """The tables equal up to the last printed digit (another numpy may round the fit differently)."""
    try:
        return all(
            np.allclose(held[s][k], coef[s][k], rtol=0, atol=0.011)
            for s in SOLVERS
            for k in ("unrolled", "compact", "build")
        )
    except (KeyError, TypeError, ValueError):
        return False


def render(coef: dict[str, dict[str, tuple[float, ...]]]) -> str:
    """The tables as they stand in shape_cost.py."""
    lines = ["RUN_NS: dict[str, dict[str, tuple[float, ...]]] = {"]
    for s in SOLVERS:
        lines.append(f'    "{s}": {{"unrolled": {coef[s]["unrolled"]}, "compact": {coef[s]["compact"]}}},')
    lines += ["}", "BUILD_S: dict[str, tuple[float, ...]] = {"]
    lines += [f'    "{s}": {coef[s]["build"]},' for s in SOLVERS]
    lines.append("}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--collect",
        nargs="+",
        metavar="JSON[=SOLVER,...]",
        help="worst_bench --json files to collect (=: those solvers only)",
    )
    ap.add_argument("--data", type=Path, default=DATA)
    ap.add_argument("--check", action="store_true", help="exit 1 unless shape_cost.py holds this fit")
    ap.add_argument(
        "--old-rule", default="fpk=32,fvk=32,fak=32,rne=30,rne_fext=30,gravity=45,aba=24,crba=24,jacobian=45"
    )
    args = ap.parse_args(argv)
    if args.collect:
        data = collect(args.collect)
        args.data.parent.mkdir(parents=True, exist_ok=True)
        args.data.write_text(json.dumps(data, indent=1, sort_keys=True) + "\n")
        print(f"{len(data['rows'])} models -> {args.data}")
    rows = json.loads(args.data.read_text())["rows"]
    coef = fit(rows)
    print(render(coef))
    old = {k: int(v) for k, v in (item.split("=") for item in args.old_rule.split(","))}
    print("\n".join(evaluation_lines(evaluate(rows, old))))
    held = {s: {**shape_cost.RUN_NS.get(s, {}), "build": shape_cost.BUILD_S.get(s)} for s in SOLVERS}
    if not _same(held, coef):
        print("shape_cost.py does not hold this fit: paste the tables above into it", file=sys.stderr)
        return 1 if args.check else 0
    print("shape_cost.py holds this fit")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
