"""Start-up time of ``exsce-gen --target print`` for the embedded Gen3 (no model argument), and for a
random 100-joint URDF chain by the direct route and by the rdflib route.

Run: python benchmarks/startup_bench.py [-n RUNS] [--src CHECKOUT] [--joints N] [--no-urdf]

Each run is a fresh process of the ``exsce-gen`` console script (the one next to this
Python), writing into a new temporary directory. Reported: the minimum over the runs of
the wall time and of the CPU time (user + sys of the child, which is what an idle core
would take: on a shared machine the wall time mostly measures the others), the median of
both, a bare ``python -c pass`` for the floor, and the import time from ``python -X
importtime`` (sum of the top-level imports of the same command, min over the runs; wall clock, so
inflated on a busy machine) with the packages that weigh most, and the CPU time of those imports
measured in the importing process. ``--src`` runs another checkout's ``gen/`` (e.g. an older
commit unpacked with ``git archive``) through the same interpreter, for before/after figures.
The 1-minute load average is printed before and after.

The URDF runs (issue 25, item 4) interleave, in every repetition, ``exsce-gen --target print --urdf
chain.urdf`` (the direct URDF → index route) with the same command through the JSON-LD → rdflib →
graph index route (``load_model(via_graph=True)``, forced by a ``python -c`` wrapper around
``exsce.cli.main``, which is what the console script runs); the chain (seeded: revolute joints with
random origins, axes, limits and inertias) is written by :func:`chain_urdf`. The ratios printed are of
figures measured in the same run, the honest comparison on a shared machine.
"""

from __future__ import annotations

import argparse
import os
import re
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

#: Packages whose import time is shown on their own (cumulative, where first imported).
HEAVY = ("numpy", "jinja2", "rdflib", "pyshacl")


def _command() -> list[str]:
    script = Path(sys.executable).with_name("exsce-gen")
    if script.exists():
        return [str(script)]
    found = shutil.which("exsce-gen")
    if found is None:
        raise SystemExit("no exsce-gen console script found (pip install -e . first)")
    return [found]


def _run(cmd: list[str], env: dict[str, str]) -> tuple[float, float, str]:
    """Wall time, CPU time (user + sys) and stderr of one run of ``cmd``."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=120, check=False)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{proc.stderr}")
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return wall, cpu, proc.stderr


#: The imports of the print path (exsce.cli, and the generator stages its generate command loads), timed by
#: the CPU clock of the importing process.
_IMPORT_CPU = (
    "import time; t = time.process_time(); import exsce.cli; exsce.cli.build_parser(); "
    "import exsce.codegen.project, exsce.output, exsce.synth.controllers; print(time.process_time() - t)"
)

_IMPORT_LINE = re.compile(r"^import time:\s+(\d+) \|\s+(\d+) \|( *)(\S+)$")


def import_times(stderr: str) -> tuple[float, dict[str, float]]:
    """Total import time (s) of ``-X importtime`` output and the cumulative time of :data:`HEAVY`."""
    total = 0.0
    heavy: dict[str, float] = {}
    for line in stderr.splitlines():
        m = _IMPORT_LINE.match(line)
        if not m:
            continue
        cumulative, depth, name = int(m.group(2)) * 1e-6, len(m.group(3)), m.group(4)
        if depth == 1:
            total += cumulative
        if name in HEAVY:
            heavy[name] = heavy.get(name, 0.0) + cumulative
    return total, heavy


#: ``exsce-gen`` with every URDF forced through its JSON-LD graph (the route before issue 25, item 4).
_VIA_GRAPH = (
    "import sys, exsce.cli as c, exsce.model.api as a\n"
    "def load(*args, **kw):\n"
    "    return a.load_model(*args, **{**kw, 'via_graph': True})\n"
    "c.load_model = load\n"
    "sys.exit(c.main())"
)


def chain_urdf(joints: int, seed: int = 25) -> str:
    """A random serial chain of ``joints`` revolute joints as URDF (physical inertias, limits)."""
    import math
    import random

    rng = random.Random(seed)

    def num(lo: float, hi: float) -> str:
        return repr(rng.uniform(lo, hi))

    parts = [f'<?xml version="1.0"?>\n<robot name="chain{joints}">']
    for k in range(joints + 1):
        a, b, c = (rng.uniform(0.001, 0.01) for _ in range(3))  # principal moments from a box: physical
        parts.append(
            f'  <link name="link{k}"><inertial><origin xyz="{num(-0.05, 0.05)} {num(-0.05, 0.05)} {num(0, 0.1)}" '
            f'rpy="{num(-math.pi, math.pi)} {num(-1.5, 1.5)} {num(-math.pi, math.pi)}"/>'
            f'<mass value="{num(0.2, 2.0)}"/><inertia ixx="{b + c!r}" iyy="{a + c!r}" izz="{a + b!r}" '
            'ixy="0" ixz="0" iyz="0"/></inertial></link>'
        )
    for k in range(1, joints + 1):
        axis = [rng.gauss(0, 1) for _ in range(3)]
        norm = math.sqrt(sum(v * v for v in axis))
        parts.append(
            f'  <joint name="joint{k}" type="revolute"><parent link="link{k - 1}"/><child link="link{k}"/>'
            f'<origin xyz="{num(-0.1, 0.1)} {num(-0.1, 0.1)} {num(0.05, 0.2)}" '
            f'rpy="{num(-math.pi, math.pi)} {num(-1.5, 1.5)} {num(-math.pi, math.pi)}"/>'
            f'<axis xyz="{" ".join(repr(v / norm) for v in axis)}"/>'
            f'<limit lower="{num(-3, -1)}" upper="{num(1, 3)}" velocity="{num(1, 3)}" effort="{num(10, 100)}"/>'
            "</joint>"
        )
    parts.append("</robot>\n")
    return "\n".join(parts)


def _figures(label: str, walls: list[float], cpus: list[float]) -> str:
    return (
        f"{label}: wall median {statistics.median(walls):.3f} s (min {min(walls):.3f}), "
        f"cpu median {statistics.median(cpus):.3f} s (min {min(cpus):.3f})"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", "--runs", type=int, default=20, help="repetitions (default 20)")
    parser.add_argument("--src", type=Path, help="checkout whose gen/ to run instead of the installed exsce")
    parser.add_argument("--joints", type=int, default=100, help="joints of the random URDF chain (default 100)")
    parser.add_argument("--no-urdf", action="store_true", help="only the embedded Gen3 (e.g. with --src before)")
    args = parser.parse_args()
    # An installed exsce has its modules byte-compiled (pip does it); without .pyc files every run would
    # compile them again (~0.5 s here), which is what PYTHONDONTWRITEBYTECODE=1 in a shell leads to.
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    if args.src is not None:
        env["PYTHONPATH"] = str(args.src.resolve() / "gen")
    cmd = _command()
    load_before = os.getloadavg()[0]
    walls, cpus, bare_walls, bare_cpus, imports, import_cpus = [], [], [], [], [], []
    heavy: dict[str, list[float]] = {}
    urdf_runs: dict[str, tuple[list[float], list[float]]] = {"direct": ([], []), "rdflib": ([], [])}
    with tempfile.TemporaryDirectory() as tmp:
        chain = Path(tmp) / "chain.urdf"
        chain.write_text(chain_urdf(args.joints), encoding="utf-8")
        for warm in ([*cmd, "--target", "print"], [*cmd, "--target", "print", "--urdf", str(chain)]):
            _run([*warm, "-q", "-o", f"{tmp}/warm"], env)  # writes the .pyc files the runs then use
            _run([sys.executable, "-c", _VIA_GRAPH, *warm[1:], "-q", "-o", f"{tmp}/warm"], env)
        for i in range(args.runs):
            if not args.no_urdf:
                urdf_args = ["--target", "print", "--urdf", str(chain), "-q"]
                for route, prefix in (("direct", cmd), ("rdflib", [sys.executable, "-c", _VIA_GRAPH])):
                    w, c, _ = _run([*prefix, *urdf_args, "-o", f"{tmp}/{route}{i}"], env)
                    urdf_runs[route][0].append(w)
                    urdf_runs[route][1].append(c)
                if i == 0:
                    a, b = (Path(tmp) / f"{r}0" for r in ("direct", "rdflib"))
                    files = [f.relative_to(b) for f in sorted(b.rglob("*")) if f.is_file()]
                    if any((a / f).read_bytes() != (b / f).read_bytes() for f in files):
                        raise SystemExit("the two URDF routes generated different files")
            w, c, _ = _run([*cmd, "--target", "print", "-o", f"{tmp}/out{i}"], env)
            walls.append(w)
            cpus.append(c)
            w, c, _ = _run([sys.executable, "-c", "pass"], env)
            bare_walls.append(w)
            bare_cpus.append(c)
            code = "import sys; from exsce.cli import main; sys.exit(main())"
            _, _, err = _run(
                [sys.executable, "-X", "importtime", "-c", code, "--target", "print", "-o", f"{tmp}/imp{i}"], env
            )
            proc = subprocess.run(
                [sys.executable, "-c", _IMPORT_CPU], env=env, capture_output=True, text=True, timeout=120, check=True
            )
            import_cpus.append(float(proc.stdout))
            total, found = import_times(err)
            imports.append(total)
            for name, t in found.items():
                heavy.setdefault(name, []).append(t)
    where = f" ({args.src})" if args.src else ""
    print(f"{os.cpu_count()} cores, load average {load_before:.2f} before, {os.getloadavg()[0]:.2f} after{where}")
    print(
        f"exsce-gen --target print, embedded Gen3, {args.runs} runs: "
        f"wall min {min(walls):.3f} s (median {statistics.median(walls):.3f}), "
        f"cpu min {min(cpus):.3f} s (median {statistics.median(cpus):.3f})"
    )
    if not args.no_urdf:
        (dw, dc), (gw, gc) = urdf_runs["direct"], urdf_runs["rdflib"]
        what = f"exsce-gen --target print --urdf, random {args.joints}-joint chain, {args.runs} runs"
        print(_figures(f"{what}, direct route", dw, dc))
        print(_figures(f"{what}, rdflib route", gw, gc))
        ratio_w = statistics.median(dw) / statistics.median(gw)
        ratio_c = statistics.median(dc) / statistics.median(gc)
        print(f"direct / rdflib (medians, same run): wall {ratio_w:.3f}, cpu {ratio_c:.3f}")

    print(f"python -c pass: wall min {min(bare_walls):.3f} s, cpu min {min(bare_cpus):.3f} s")
    shown = ", ".join(f"{n} {min(heavy[n]):.3f}" for n in HEAVY if n in heavy)
    absent = [n for n in HEAVY if n not in heavy]
    print(f"imports of the print path: cpu min {min(import_cpus):.3f} s")
    print(
        f"imports (-X importtime, wall clock, min): total {min(imports):.3f} s; {shown}"
        + (f"; not imported: {', '.join(absent)}" if absent else "")
    )


if __name__ == "__main__":
    main()
