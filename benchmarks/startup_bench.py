"""Start-up time of ``exsce-gen --target print`` for the embedded Gen3 (no model argument).

Run: python benchmarks/startup_bench.py [-n RUNS] [--src CHECKOUT]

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


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("-n", "--runs", type=int, default=20, help="repetitions (default 20)")
    parser.add_argument("--src", type=Path, help="checkout whose gen/ to run instead of the installed exsce")
    args = parser.parse_args()
    env = dict(os.environ)
    if args.src is not None:
        env["PYTHONPATH"] = str(args.src.resolve() / "gen")
    cmd = _command()
    load_before = os.getloadavg()[0]
    walls, cpus, bare_walls, bare_cpus, imports, import_cpus = [], [], [], [], [], []
    heavy: dict[str, list[float]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for i in range(args.runs):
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
