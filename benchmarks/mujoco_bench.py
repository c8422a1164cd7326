"""mujoco target vs sim target: closed-loop cycles per second for the Gen3 (issue 10).

Run: python benchmarks/mujoco_bench.py [--world WORLD_FILE] [--seconds 20] [--repeats 5]

Loops (each: the generated gravity-compensation controller, effort clamping, one step, no CSV log):

* ``sim``: the sim target (semi-implicit Euler on the generated ABA);
* ``mujoco``: the mujoco target (one ``mj_step``, Euler, 1 ms) in free space, and in ``--world`` if given
  (e.g. ``tests/data/world/published-door.world.json``: the hbrs building C with its door, the Gen3 upright);
* ``mujoco, wall``: the same with a joint PD pressing the wrist against a box wall (contacts every step,
  counted, not logged);
* ``python``: the design the target did not choose — a Python loop calling ``mujoco.mj_step`` and the
  same generated controller compiled into a shared library, through ``ctypes``.

Each figure is the median over ``--repeats`` runs of the CPU-time cycles per second that ``main`` prints
(for ``python``: ``time.process_time``); the 1-minute load average is printed with them.
"""

from __future__ import annotations

import argparse
import ctypes
import os
import re
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

Q0 = ["0", "0.3", "0", "1", "0", "0.5", "0"]
RATE = re.compile(r"([0-9.]+) cycles/s")


def sh(*cmd: str, cwd: Path | None = None) -> str:
    return subprocess.run(cmd, check=True, capture_output=True, text=True, cwd=cwd, timeout=600).stdout


def build(out: Path, *args: str) -> Path:
    sh("exsce-gen", *args, "-o", str(out), "-q")
    sh("cmake", "-S", str(out), "-B", str(out / "build"), "-DCMAKE_BUILD_TYPE=Release")
    sh("cmake", "--build", str(out / "build"))
    return out / "build" / "main"


def rate(exe: Path, seconds: float, repeats: int, *extra: str) -> float:
    rates = []
    for _ in range(repeats):
        text = sh(str(exe), "--duration", str(seconds), "--no-log", *extra, cwd=exe.parent)
        rates.append(float(RATE.search(text).group(1)))  # type: ignore[union-attr]
    return statistics.median(rates)


def python_rate(project: Path, seconds: float, repeats: int) -> float:
    """The Python-driven alternative: mujoco.mj_step in Python + the generated controller via ctypes."""
    import mujoco
    import numpy as np

    lib = project / "libctl.so"
    sources = sorted(str(p) for p in (project / "src").glob("*.c"))
    sh("cc", "-O3", "-DNDEBUG", "-shared", "-fPIC", "-I", str(project / "include"), *sources, "-o", str(lib), "-lm")
    ctl = ctypes.CDLL(str(lib)).gen3_controller
    m = mujoco.MjModel.from_xml_path(str(project / "world.xml"))
    d = mujoco.MjData(m)
    limits = np.array([39.0] * 4 + [9.0] * 3)
    q, qd, tau = (np.zeros(7) for _ in range(3))
    ptr = ctypes.POINTER(ctypes.c_double)
    pq, pqd, ptau = (a.ctypes.data_as(ptr) for a in (q, qd, tau))
    n = int(seconds / m.opt.timestep)
    rates = []
    for _ in range(repeats):
        mujoco.mj_resetData(m, d)
        d.qpos[:7] = [float(v) for v in Q0]
        c0 = time.process_time()
        for _k in range(n):
            q[:] = d.qpos[:7]
            qd[:] = d.qvel[:7]
            ctl(pq, pqd, ptau)
            d.qfrc_applied[:7] = np.clip(tau, -limits, limits)
            mujoco.mj_step(m, d)
        rates.append(n / (time.process_time() - c0))
    return statistics.median(rates)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", type=Path, help="world file for the mujoco loop (default: the Gen3 in free space)")
    ap.add_argument("--seconds", type=float, default=20.0, help="simulated seconds per run (1 ms steps)")
    ap.add_argument("--repeats", type=int, default=5)
    args = ap.parse_args()
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        sim = build(root / "sim", "--target", "sim", "--q0", *Q0)
        mj = build(root / "mj", "--target", "mujoco", "--q0", *Q0)
        mjh = build(root / "mjh", "--target", "mujoco", "--world", str(args.world)) if args.world else None
        from exsce.env.world.mjcf_robot import WORLD_CONAFFINITY, WORLD_CONTYPE, robot_mjcf_document
        from exsce.model import load_default_model

        wall = (
            '<body name="plan_walls"><geom name="wall_east" type="box" pos="0.65 0 1" size="0.05 1 1" '
            f'solref="0.005 1" contype="{WORLD_CONTYPE}" conaffinity="{WORLD_CONAFFINITY}"/></body>\n  </worldbody>'
        )
        (root / "wall.xml").write_text(robot_mjcf_document(load_default_model()).replace("</worldbody>", wall, 1))
        pd = ["--controller", "pd", "--q0", "0", "0.6", *["0"] * 5, "--q-target", "0", "1.0", *["0"] * 5]
        mjw = build(root / "mjw", "--target", "mujoco", "--mjcf", str(root / "wall.xml"), *pd)
        s = args.seconds
        figures = {
            "sim target": rate(sim, s, args.repeats),
            "mujoco target (free space)": rate(mj, s, args.repeats, "--no-contacts"),
            "mujoco target, PD against a wall (contacts every step)": rate(mjw, s, args.repeats, "--no-contacts"),
            "Python loop: mujoco.mj_step + controller via ctypes (free space)": python_rate(
                root / "mj", min(s, 5.0), args.repeats
            ),
        }
        if mjh is not None:
            assert args.world is not None
            figures[f"mujoco target (world {args.world.name})"] = rate(mjh, s, args.repeats, "--no-contacts")
    for what, r in figures.items():
        print(f"{what}: {r / 1e3:.0f} k cycles/s ({1e6 / r:.2f} µs/cycle)")


if __name__ == "__main__":
    main()
