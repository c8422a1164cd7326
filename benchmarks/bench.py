# ruff: noqa: E501
"""Benchmark: generated Gen3 RNE/FPK vs Pinocchio C++ (same machine, same run) + generation times.

Usage (from the repository root)::

    python benchmarks/bench.py [--eigen DIR] [--rounds 9] [--calls 500000] [--no-pinocchio] [--model embedded|urdf]

Pinocchio's C++ headers and library come from the ``pin`` wheel (``site-packages/cmeel.prefix``);
Eigen from the ``cmeel-eigen`` wheel (``pip install cmeel-eigen``, or ``--eigen`` pointing at a
folder that contains ``Eigen/``). Compiling the Pinocchio benchmark takes about two minutes.
Both harnesses cycle through the same 1024 pseudo-random inputs (q ∈ [−π, π], qd, qdd ∈ [−1, 1]),
time ``--calls`` calls per round and report the median of ``--rounds`` rounds in ns per call.
The Pinocchio model is built in C++ from the same numbers as the generated code (JointModelRZ for
z axes, as buildModelFromUrdf does).
"""

from __future__ import annotations

import argparse
import math
import platform
import random
import shutil
import statistics
import subprocess
import sys
import sysconfig
import tempfile
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "gen"))

from exsce.codegen import generate_sources  # noqa: E402
from exsce.model.index import Body, Frame, Inertia, Joint, JointType, Pose, RobotModel  # noqa: E402

SOLVERS = ("rne", "fpk", "aba", "crba")
GEN3_URDF = REPO.parent / "shared" / "reference" / "kinova_gen3" / "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf"

LCG = """
static unsigned long long lcg_state = 88172645463325252ULL;
static double uniform(double lo, double hi)
{
    lcg_state = lcg_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return lo + (hi - lo) * (double)(lcg_state >> 11) / 9007199254740992.0;
}
"""

C_HARNESS = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "@HEADER@"
#define DOF @DOF@
#define NB @NB@
#define NIN 1024
@LCG@
static double Q[NIN][DOF], QD[NIN][DOF], QDD[NIN][DOF];
volatile double sink;
static double now(void) { struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec * 1e9 + t.tv_nsec; }
static int cmp(const void *a, const void *b) { double x = *(const double *)a, y = *(const double *)b; return (x > y) - (x < y); }
int main(int argc, char **argv)
{
    long calls = argc > 1 ? atol(argv[1]) : 500000;
    int rounds = argc > 2 ? atoi(argv[2]) : 9;
    double t[64], tau[DOF], body[NB][12], frame[12];
    int i, k, r;
    for (i = 0; i < NIN; i++) for (k = 0; k < DOF; k++) {
        Q[i][k] = uniform(-3.141592653589793, 3.141592653589793); QD[i][k] = uniform(-1, 1); QDD[i][k] = uniform(-1, 1);
    }
    for (r = 0; r < rounds; r++) {
        double t0 = now(); long n;
        for (n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); @PREFIX@_rne(Q[j], QD[j], QDD[j], tau); sink += tau[0]; }
        t[r] = (now() - t0) / calls;
    }
    qsort(t, rounds, sizeof t[0], cmp); printf("rne %.2f\n", t[rounds / 2]);
    for (r = 0; r < rounds; r++) {
        double t0 = now(); long n;
        for (n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); @PREFIX@_fpk(Q[j], body, frame); sink += frame[9]; }
        t[r] = (now() - t0) / calls;
    }
    qsort(t, rounds, sizeof t[0], cmp); printf("fpk %.2f\n", t[rounds / 2]);
    {
        static double qdd[DOF], M[DOF][DOF];
        for (r = 0; r < rounds; r++) {
            double t0 = now(); long n;
            for (n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); @PREFIX@_aba(Q[j], QD[j], QDD[j], qdd); sink += qdd[0]; }
            t[r] = (now() - t0) / calls;
        }
        qsort(t, rounds, sizeof t[0], cmp); printf("aba %.2f\n", t[rounds / 2]);
        for (r = 0; r < rounds; r++) {
            double t0 = now(); long n;
            for (n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); @PREFIX@_crba(Q[j], M); sink += M[0][DOF - 1]; }
            t[r] = (now() - t0) / calls;
        }
        qsort(t, rounds, sizeof t[0], cmp); printf("crba %.2f\n", t[rounds / 2]);
        @PREFIX@_aba(Q[0], QD[0], QDD[0], qdd);
        for (k = 0; k < DOF; k++) printf("%s%.17g", k ? " " : "checkaba ", qdd[k]);
        printf("\n");
    }
    @PREFIX@_rne(Q[0], QD[0], QDD[0], tau);
    for (k = 0; k < DOF; k++) printf("%s%.17g", k ? " " : "check ", tau[k]);
    printf("\n");
    return 0;
}
"""

CPP_HARNESS = r"""
#include <pinocchio/multibody.hpp>
#include <pinocchio/algorithm/rnea.hpp>
#include <pinocchio/algorithm/kinematics.hpp>
#include <pinocchio/algorithm/aba.hpp>
#include <pinocchio/algorithm/crba.hpp>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <vector>
#define DOF @DOF@
#define NIN 1024
@LCG@
volatile double sink;
int main(int argc, char **argv)
{
    using namespace pinocchio;
    long calls = argc > 1 ? atol(argv[1]) : 500000;
    int rounds = argc > 2 ? atoi(argv[2]) : 9;
    Model model;
    model.gravity.linear(Eigen::Vector3d(@GRAVITY@));
@BUILD@
    Data data(model);
    std::vector<Eigen::VectorXd> Q(NIN, Eigen::VectorXd(DOF)), QD(NIN, Eigen::VectorXd(DOF)), QDD(NIN, Eigen::VectorXd(DOF));
    for (int i = 0; i < NIN; i++) for (int k = 0; k < DOF; k++) {
        Q[i][k] = uniform(-3.141592653589793, 3.141592653589793); QD[i][k] = uniform(-1, 1); QDD[i][k] = uniform(-1, 1);
    }
    std::vector<double> t(rounds);
    for (int r = 0; r < rounds; r++) {
        auto t0 = std::chrono::steady_clock::now();
        for (long n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); rnea(model, data, Q[j], QD[j], QDD[j]); sink += data.tau[0]; }
        t[r] = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / calls;
    }
    std::sort(t.begin(), t.end()); printf("rne %.2f\n", t[rounds / 2]);
    for (int r = 0; r < rounds; r++) {
        auto t0 = std::chrono::steady_clock::now();
        for (long n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); forwardKinematics(model, data, Q[j]); sink += data.oMi[DOF].translation()[0]; }
        t[r] = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / calls;
    }
    std::sort(t.begin(), t.end()); printf("fpk %.2f\n", t[rounds / 2]);
    for (int r = 0; r < rounds; r++) {
        auto t0 = std::chrono::steady_clock::now();
        for (long n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); aba(model, data, Q[j], QD[j], QDD[j]); sink += data.ddq[0]; }
        t[r] = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / calls;
    }
    std::sort(t.begin(), t.end()); printf("aba %.2f\n", t[rounds / 2]);
    for (int r = 0; r < rounds; r++) {
        auto t0 = std::chrono::steady_clock::now();
        for (long n = 0; n < calls; n++) { int j = (int)(n & (NIN - 1)); crba(model, data, Q[j]); sink += data.M(0, DOF - 1); }
        t[r] = std::chrono::duration<double, std::nano>(std::chrono::steady_clock::now() - t0).count() / calls;
    }
    std::sort(t.begin(), t.end()); printf("crba %.2f\n", t[rounds / 2]);
    aba(model, data, Q[0], QD[0], QDD[0]);
    for (int k = 0; k < DOF; k++) printf("%s%.17g", k ? " " : "checkaba ", data.ddq[k]);
    printf("\n");
    /* check: torques of input 0 */
    rnea(model, data, Q[0], QD[0], QDD[0]);
    for (int k = 0; k < DOF; k++) printf("%s%.17g", k ? " " : "check ", data.tau[k]);
    printf("\n");
    return 0;
}
"""


def _vec(v) -> str:
    return ", ".join(repr(float(x)) for x in v)


def _se3(pose: Pose) -> str:
    r = ", ".join(repr(float(x)) for row in pose.rotation for x in row)
    return f"SE3((Eigen::Matrix3d() << {r}).finished(), Eigen::Vector3d({_vec(pose.translation)}))"


def pinocchio_build_code(model: RobotModel) -> str:
    """C++ statements building ``model`` in Pinocchio (fixed joints merged like the URDF parser)."""
    lines = []
    attach = {model.root: ("0", Pose())}
    for j in model.joints:
        pj, xp = attach[j.parent]
        x = xp.compose(j.placement).compose(Pose(translation=j.offset))
        if j.type is JointType.FIXED:
            attach[j.child] = (pj, x)
        else:
            var = f"j_{len(lines)}"
            if j.type is JointType.REVOLUTE and tuple(j.axis) == (0.0, 0.0, 1.0):
                jm = "JointModelRZ()"
            elif j.type is JointType.REVOLUTE:
                jm = f"JointModelRevoluteUnaligned(Eigen::Vector3d({_vec(j.axis)}))"
            else:
                jm = f"JointModelPrismaticUnaligned(Eigen::Vector3d({_vec(j.axis)}))"
            lines.append(f'    JointIndex {var} = model.addJoint({pj}, {jm}, {_se3(x)}, "{j.name}");')
            attach[j.child] = (var, Pose())
        b = model.body(j.child)
        jid, xb = attach[j.child]
        if b.inertia is not None and b.inertia.mass > 0 and jid != "0":
            i = b.inertia
            rot = ", ".join(repr(float(v)) for row in i.rotational for v in row)
            lines.append(
                f"    model.appendBodyToJoint({jid}, Inertia({i.mass!r}, Eigen::Vector3d({_vec(i.com)}), "
                f"(Eigen::Matrix3d() << {rot}).finished()), {_se3(xb)});"
            )
    return "\n".join(lines)


def run(cmd, **kw):
    return subprocess.run(cmd, check=True, capture_output=True, text=True, **kw)


def random_chain(n: int, seed: int = 0) -> RobotModel:
    rnd = random.Random(seed)
    bodies = [Body("base", "urn:bench:base", "base_root")]
    frames = [Frame("base_root", "urn:bench:base_root", "base")]
    joints = []
    for k in range(1, n + 1):
        parent = bodies[-1].name
        link = f"link{k}"
        m = rnd.uniform(0.5, 2.0)
        a, b, c = (rnd.uniform(0.001, 0.01) for _ in range(3))
        inertia = Inertia(
            m, (rnd.uniform(-0.1, 0.1), 0.0, 0.05), ((m * (b + c), 0, 0), (0, m * (a + c), 0), (0, 0, m * (a + b)))
        )
        bodies.append(Body(link, f"urn:bench:{link}", f"{link}_root", inertia, f"joint{k}"))
        frames.append(Frame(f"{link}_root", f"urn:bench:{link}_root", link))
        ang = rnd.choice([0.0, math.pi / 2, -math.pi / 2])
        c_, s_ = round(math.cos(ang)), round(math.sin(ang))
        placement = Pose(((1.0, 0.0, 0.0), (0.0, c_, -s_), (0.0, s_, c_)), (0.0, 0.0, rnd.uniform(0.05, 0.3)))
        frames.append(Frame(f"{parent}_joint{k}", f"urn:bench:{parent}_joint{k}", parent, placement))
        joints.append(
            Joint(
                f"joint{k}",
                f"urn:bench:joint{k}",
                JointType.REVOLUTE,
                parent,
                link,
                f"{parent}_joint{k}",
                f"{link}_root",
                placement,
            )
        )
    return RobotModel(f"chain{n}", "base", tuple(bodies), tuple(joints), tuple(frames))


def generation_times() -> list[tuple[str, float, float]]:
    """(case, seconds load+validate+synthesize+emit, seconds synthesize+emit only)."""
    from exsce.model.api import load_model
    from exsce.model.urdf_writer import model_to_urdf

    out = []
    t0 = time.perf_counter()
    model = load_model().model
    t1 = time.perf_counter()
    generate_sources(model, ["rne", "fpk", "gravity"])
    t2 = time.perf_counter()
    out.append(("gen3 (embedded JSON-LD)", t2 - t0, t2 - t1))
    if GEN3_URDF.exists():
        t0 = time.perf_counter()
        model = load_model(urdf=GEN3_URDF).model
        t1 = time.perf_counter()
        generate_sources(model, ["rne", "fpk", "gravity"])
        t2 = time.perf_counter()
        out.append(("gen3 (URDF)", t2 - t0, t2 - t1))
    with tempfile.TemporaryDirectory() as d:
        for n in (25, 50, 100):
            path = Path(d) / f"chain{n}.urdf"
            path.write_text(model_to_urdf(random_chain(n), continuous_as_revolute=True))
            t0 = time.perf_counter()
            model = load_model(urdf=path).model
            t1 = time.perf_counter()
            generate_sources(model, ["rne", "fpk", "gravity"])
            t2 = time.perf_counter()
            out.append((f"chain of {n} (URDF)", t2 - t0, t2 - t1))
    return out


def sim_cycles_per_second(model: RobotModel, work: Path, duration: float = 60.0) -> dict[str, float]:
    """Cycles per second of the sim target's closed loop (controller + clamping + ABA step), no log."""
    from exsce.codegen import generate_project

    out = {}
    for controller in ("gravity", "cartesian-damping"):
        d = work / f"sim-{controller}"
        generate_project(model, target="sim", out_dir=d, controller=controller)
        run(["cmake", "-S", str(d), "-B", str(d / "build"), "-DCMAKE_BUILD_TYPE=Release"])
        run(["cmake", "--build", str(d / "build")])
        text = run([str(d / "build" / "main"), "--no-log", "--duration", str(duration)]).stdout
        out[controller] = float(text.split(" cycles/s")[0].split(",")[-1].split()[-1])
    return out


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--eigen", type=Path, help="folder containing Eigen/ (default: from the cmeel-eigen wheel)")
    ap.add_argument("--rounds", type=int, default=9)
    ap.add_argument("--calls", type=int, default=500000)
    ap.add_argument("--no-pinocchio", action="store_true")
    ap.add_argument("--model", choices=["embedded", "urdf"], default="urdf")
    ap.add_argument("--keep", type=Path, help="keep the build folder here")
    args = ap.parse_args()
    from exsce.model.api import load_model

    model = load_model(urdf=GEN3_URDF).model if args.model == "urdf" and GEN3_URDF.exists() else load_model().model
    work = Path(tempfile.mkdtemp(prefix="exsce-bench-")) if args.keep is None else args.keep
    work.mkdir(parents=True, exist_ok=True)
    gen = generate_sources(model, ["rne", "fpk", "aba", "crba"])
    for rel, text in gen.files().items():
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        (work / rel).write_text(text)
    subst = {
        "@HEADER@": gen.header_name,
        "@DOF@": str(model.dof),
        "@NB@": str(len(model.bodies) - 1),
        "@PREFIX@": gen.prefix,
        "@LCG@": LCG,
        "@GRAVITY@": "0.0, 0.0, -9.81",
    }
    c = C_HARNESS
    for k, v in subst.items():
        c = c.replace(k, v)
    (work / "bench_exsce.c").write_text(c)
    cc = shutil.which("gcc") or "cc"
    run(
        [
            cc,
            "-std=c99",
            "-O3",
            "-DNDEBUG",
            "-I",
            str(work / "include"),
            str(work / "bench_exsce.c"),
            str(work / "src" / f"{gen.prefix}_rne.c"),
            str(work / "src" / f"{gen.prefix}_fpk.c"),
            str(work / "src" / f"{gen.prefix}_aba.c"),
            str(work / "src" / f"{gen.prefix}_crba.c"),
            "-o",
            str(work / "bench_exsce"),
            "-lm",
        ]
    )
    results = {}
    pin_results = {}
    if not args.no_pinocchio:
        prefix = Path(sysconfig.get_paths()["purelib"]) / "cmeel.prefix"
        eigen = args.eigen
        if eigen is None:
            cand = prefix / "include" / "eigen3"
            if (cand / "Eigen").exists():
                eigen = cand
        if eigen is None or not (prefix / "include" / "pinocchio").exists():
            print("Pinocchio C++ headers or Eigen not found: skipping Pinocchio (pip install cmeel-eigen)")
        else:
            cpp = CPP_HARNESS.replace("@BUILD@", pinocchio_build_code(model))
            for k, v in subst.items():
                cpp = cpp.replace(k, v)
            (work / "bench_pinocchio.cpp").write_text(cpp)
            print("compiling the Pinocchio benchmark (about 2 minutes)...", flush=True)
            defs = [
                "-DBOOST_MPL_LIMIT_LIST_SIZE=30",
                "-DBOOST_MPL_LIMIT_VECTOR_SIZE=30",
                "-DBOOST_MPL_CFG_NO_PREPROCESSED_HEADERS",
                "-DBOOST_FUSION_INVOKE_MAX_ARITY=12",
            ]
            run(
                [
                    "g++",
                    "-std=c++17",
                    "-O3",
                    "-DNDEBUG",
                    *defs,
                    "-I",
                    str(prefix / "include"),
                    "-I",
                    str(eigen),
                    str(work / "bench_pinocchio.cpp"),
                    "-o",
                    str(work / "bench_pinocchio"),
                    f"-L{prefix / 'lib'}",
                    f"-Wl,-rpath,{prefix / 'lib'}",
                ]
            )
    # both in the same run, alternating; the median over the repetitions of each median
    reps = {"exsce": [], "pinocchio": []}
    checks = {}
    for _ in range(3):
        for who, exe in (("exsce", work / "bench_exsce"), ("pinocchio", work / "bench_pinocchio")):
            if not exe.exists():
                continue
            out = run([str(exe), str(args.calls), str(args.rounds)]).stdout
            reps[who].append(
                {ln.split()[0]: float(ln.split()[1]) for ln in out.splitlines() if ln.split()[0] in SOLVERS}
            )
            checks[who] = [float(x) for ln in out.splitlines() if ln.startswith("check ") for x in ln.split()[1:]]
            checks[who + "-aba"] = [
                float(x) for ln in out.splitlines() if ln.startswith("checkaba ") for x in ln.split()[1:]
            ]
    results = {k: statistics.median(r[k] for r in reps["exsce"]) for k in SOLVERS}
    pin_results = {k: statistics.median(r[k] for r in reps["pinocchio"]) for k in SOLVERS} if reps["pinocchio"] else {}
    if "pinocchio" in checks:
        err = max(abs(a - b) for a, b in zip(checks["exsce"], checks["pinocchio"], strict=True))
        scale = max(1.0, *map(abs, checks["pinocchio"]))
        print(
            f"check: generated rne vs Pinocchio rnea on input 0: max difference {err:.2e} (relative {err / scale:.1e})"
        )
        err = max(abs(a - b) for a, b in zip(checks["exsce-aba"], checks["pinocchio-aba"], strict=True))
        scale = max(1.0, *map(abs, checks["pinocchio-aba"]))
        print(
            f"check: generated aba vs Pinocchio aba on input 0: max difference {err:.2e} (relative {err / scale:.1e})"
        )
    print(
        f"machine: {platform.processor() or platform.machine()}, {platform.system()} {platform.release()}, "
        f"python {platform.python_version()}"
    )
    print(
        f"model: {model.name} ({model.dof} dof), median of {args.rounds} rounds x {args.calls} calls, 1024 cycled inputs"
    )
    targets = {"rne": 0.25, "fpk": 0.40, "aba": 0.30, "crba": 0.50}
    for solver in SOLVERS:
        line = f"  {solver:4s}: exsce {results[solver]:8.1f} ns/call"
        if solver in pin_results:
            line += (
                f"   pinocchio {pin_results[solver]:8.1f} ns/call   ratio {results[solver] / pin_results[solver]:.3f}"
                f" (target <= {targets[solver]:.2f})"
            )
        print(line)
    sims = sim_cycles_per_second(model, work)
    print("sim target (no log, Release, 60 s simulated at 1 ms):")
    for controller, cps in sims.items():
        print(f"  controller {controller:18s} {cps:12.0f} cycles/s ({1e9 / cps:.0f} ns per cycle)")
    print("generation time (load + validate + synthesize + emit rne, fpk, gravity; synthesize + emit only):")
    for case, total, synth in generation_times():
        print(f"  {case:28s} {total:7.3f} s   ({synth:.3f} s synth+emit)")
    print(f"build folder: {work}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
