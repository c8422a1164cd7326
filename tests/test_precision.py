"""Single precision (``exsce-gen --precision float``): float literals, the float sincos batch, the
error of the float solvers against the double ones on the embedded Gen3, and an MCU-like build.

``python tests/test_precision.py`` prints the measured errors (the numbers stated in the float
header, ``exsce.codegen.project.FLOAT_ERROR``, and in docs/precision.md).
"""

from __future__ import annotations

import ctypes
import math
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.cli import main as gen_main
from exsce.codegen import generate_sources
from exsce.codegen.emit import c_float
from exsce.codegen.project import FLOAT_ERROR, _env
from exsce.model import load_default_model

from codegen_support import write_generated

SOLVERS = ("rne", "aba", "crba", "fpk")
STATES = 10_000
WARNINGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wdouble-promotion"]
#: libm functions of double precision (and the math of the C runtime on soft-double MCUs) that a
#: float library must not call: a double that slipped in shows up as one of them in ``nm``.
DOUBLE_SYMBOLS = ("sin", "cos", "sincos", "tan", "sqrt", "fabs", "exp", "log", "pow", "atan2", "fmin", "fmax")


# -- literals ----------------------------------------------------------------------------------
def test_float_literals_read_back_as_the_nearest_float() -> None:
    rng = np.random.default_rng(1)
    values = [0.0, 1.0, 0.1, -0.1, 1.5, 9.81, 1e-30, 3.4e38, 2.0**-149, 1 / 3]
    values += list(rng.normal(size=300) * 10.0 ** rng.integers(-8, 8, size=300))
    for v in values:
        lit = c_float(v)
        assert lit.endswith("f") and ("." in lit or "e" in lit), lit
        # numpy's conversion (round to nearest) is the oracle; the literal is what a C compiler reads
        assert np.float32(float(lit[:-1])) == np.float32(v), (v, lit)
        assert len(lit) <= 16, lit  # shortest round-trip form: at most 9 significant digits
    with pytest.raises(ValueError):
        c_float(1e39)


# -- compiling -----------------------------------------------------------------------------------
def build_gen3(directory: Path, precision: str) -> ctypes.CDLL:
    """The embedded Gen3's solvers in ``precision``, as a shared library (gcc -O2, warnings as errors)."""
    gen = generate_sources(load_default_model(), SOLVERS, precision=precision)
    directory.mkdir(parents=True, exist_ok=True)
    sources = write_generated(gen, directory)
    lib = directory / f"libgen3_{precision}.so"
    cmd = ["gcc", *WARNINGS, "-O2", "-shared", "-fPIC", "-I", str(directory / "include"), *map(str, sources)]
    subprocess.run([*cmd, "-o", str(lib), "-lm"], check=True, capture_output=True, text=True, timeout=120)
    return ctypes.CDLL(str(lib))


class Gen3:
    """ctypes calls of one build (arrays of float32 or float64)."""

    def __init__(self, lib: ctypes.CDLL, dtype: type) -> None:
        self.lib, self.dtype = lib, dtype
        self.ctype = ctypes.c_float if dtype is np.float32 else ctypes.c_double

    def _p(self, a: np.ndarray):
        return a.ctypes.data_as(ctypes.POINTER(self.ctype))

    def call(self, name: str, inputs: list[np.ndarray], out_shapes: list[tuple[int, ...]]) -> list[np.ndarray]:
        ins = [np.ascontiguousarray(x, dtype=self.dtype) for x in inputs]
        outs = [np.zeros(s, dtype=self.dtype) for s in out_shapes]
        getattr(self.lib, f"gen3_{name}")(*(self._p(a) for a in ins + outs))
        return outs


def random_states(n: int, seed: int = 12) -> dict[str, np.ndarray]:
    """q within the model's limits (continuous joints: one turn), qd within the velocity limits,
    qdd in +-10 rad/s^2."""
    rng = np.random.default_rng(seed)
    joints = load_default_model().movable_joints()
    lo = np.array([j.limits.lower if j.limits.lower is not None else -math.pi for j in joints])
    hi = np.array([j.limits.upper if j.limits.upper is not None else math.pi for j in joints])
    vel = np.array([j.limits.velocity for j in joints], dtype=float)
    d = len(joints)
    return {
        "q": rng.uniform(lo, hi, size=(n, d)),
        "qd": rng.uniform(-vel, vel, size=(n, d)),
        "qdd": rng.uniform(-10.0, 10.0, size=(n, d)),
    }


def _outputs(g: Gen3, solver: str, s: dict[str, np.ndarray], k: int) -> np.ndarray:
    q, qd = s["q"][k], s["qd"][k]
    if solver == "rne":
        return g.call("rne", [q, qd, s["qdd"][k]], [(7,)])[0]
    if solver == "aba":
        return g.call("aba", [q, qd, s["tau_rne"][k]], [(7,)])[0]
    if solver == "crba":
        return g.call("crba", [q], [(7, 7)])[0].ravel()
    _body, frame = g.call("fpk", [q], [(8, 12), (12,)])
    return frame


def measure(single: Gen3, double: Gen3, n: int = STATES) -> dict[str, dict[str, float]]:
    """Per solver: max and RMS absolute error of the float build against the double one (inputs
    rounded to float for the float build), the max error relative to the output scale (max |output|
    of the double build over all states) and the RMS of the per-state relative error (max-norm)."""
    s = random_states(n)
    # ABA's torques: those that give the random qdd (double RNE), so its qdd has physical magnitudes
    s["tau_rne"] = np.array([_outputs(double, "rne", s, k) for k in range(n)])
    report = {}
    for solver in SOLVERS:
        ref = np.array([_outputs(double, solver, s, k) for k in range(n)])
        got = np.array([_outputs(single, solver, s, k) for k in range(n)], dtype=float)
        err = np.abs(got - ref)
        scale = float(np.max(np.abs(ref)))
        per_state = np.max(err, axis=1) / np.maximum(np.max(np.abs(ref), axis=1), 1e-300)
        report[solver] = {
            "max_abs": float(err.max()),
            "rms_abs": float(np.sqrt(np.mean(err**2))),
            "scale": scale,
            "max_rel_scale": float(err.max()) / scale,
            "rms_rel_state": float(np.sqrt(np.mean(per_state**2))),
        }
    return report


@pytest.fixture(scope="module")
def gen3_builds(tmp_path_factory) -> tuple[Gen3, Gen3]:
    base = tmp_path_factory.mktemp("precision")
    return Gen3(build_gen3(base / "float", "float"), np.float32), Gen3(
        build_gen3(base / "double", "double"), np.float64
    )


def test_float_solvers_match_double_on_the_gen3(gen3_builds) -> None:
    single, double = gen3_builds
    report = measure(single, double)
    # The bound a user can rely on: 1e-4 of the torque scale for RNE (and of the scale of each output).
    for solver, r in report.items():
        assert r["max_rel_scale"] < 1e-4, (solver, r)
    # The numbers stated in the float header and docs/precision.md hold (and are not far too loose).
    measured_values = {k: report[k]["max_rel_scale"] for k in ("rne", "aba")} | {"rne_abs": report["rne"]["max_abs"]}
    for solver, measured in measured_values.items():
        stated = float(FLOAT_ERROR[solver])
        assert measured <= stated, f"{solver}: measured {measured:.2g} > the stated {stated:g}: update FLOAT_ERROR"
        assert measured > stated / 10, f"{solver}: measured {measured:.2g} < the stated {stated:g} / 10"
    # The float build really is single precision: its error is far above double rounding.
    assert report["rne"]["max_rel_scale"] > 1e-8


def main() -> None:
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        single = Gen3(build_gen3(Path(tmp) / "float", "float"), np.float32)
        double = Gen3(build_gen3(Path(tmp) / "double", "double"), np.float64)
        report = measure(single, double)
    print(f"float vs double, embedded Gen3, {STATES} random states")
    for solver, r in report.items():
        print(
            f"  {solver:5s} max abs {r['max_abs']:.3g}  rms abs {r['rms_abs']:.3g}  scale {r['scale']:.3g}  "
            f"max/scale {r['max_rel_scale']:.3g}  rms per-state rel {r['rms_rel_state']:.3g}"
        )


if __name__ == "__main__":
    main()


# -- the float sincos batch ------------------------------------------------------------------------
def _sincos_lib(directory: Path, precision: str) -> ctypes.CDLL:
    helper = _env.get_template("sincos.c.j2").render(precision=precision)
    real = "float" if precision == "float" else "double"
    source = directory / f"sincos_{precision}.c"
    source.write_text(
        "#include <float.h>\n#include <math.h>\n\n"
        + helper
        + f"\nvoid run(int n, const {real} *x, {real} *s, {real} *c);\n"
        + f"void run(int n, const {real} *x, {real} *s, {real} *c) {{ exsce_sincos_n(n, x, s, c); }}\n"
    )
    lib = directory / f"libsincos_{precision}.so"
    cmd = ["gcc", *WARNINGS, "-O2", "-shared", "-fPIC", str(source), "-o", str(lib), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True, text=True, timeout=60)
    return ctypes.CDLL(str(lib))


def _run_sincos(lib: ctypes.CDLL, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x = np.ascontiguousarray(x, dtype=np.float32)
    s, c = np.zeros_like(x), np.zeros_like(x)
    p = ctypes.POINTER(ctypes.c_float)
    lib.run(ctypes.c_int(x.size), x.ctypes.data_as(p), s.ctypes.data_as(p), c.ctypes.data_as(p))
    return s, c


def test_float_sincos_batch_is_accurate(tmp_path) -> None:
    lib = _sincos_lib(tmp_path, "float")
    rng = np.random.default_rng(3)
    quadrants = np.arange(-12, 13) * (np.pi / 4)  # the reduction's boundaries, each quadrant
    x = np.concatenate([rng.uniform(-7.0, 7.0, 200_000), rng.uniform(-8192.0, 8192.0, 50_000), quadrants])
    x = x.astype(np.float32)
    s, c = _run_sincos(lib, x)
    exact = x.astype(np.float64)
    err = max(np.max(np.abs(s - np.sin(exact))), np.max(np.abs(c - np.cos(exact))))
    # float rounding of a result in [-1, 1] alone is up to 6e-8; the kernels add about as much
    assert err < 1.5e-7, err  # measured 9.2e-8 (float-rounded exact values: 6.7e-8)
    # one angle beyond the fast range, or not finite: the whole batch goes through sinf/cosf
    for odd in (1.0e5, math.inf, math.nan):
        xs = np.array([0.5, odd], dtype=np.float32)
        s2, c2 = _run_sincos(lib, xs)
        assert abs(s2[0] - math.sin(0.5)) < 1e-7 and abs(c2[0] - math.cos(0.5)) < 1e-7
        if math.isfinite(odd):
            assert abs(s2[1] - math.sin(np.float32(odd))) < 1e-6
        else:
            assert math.isnan(s2[1]) and math.isnan(c2[1])


# -- MCU-like build -----------------------------------------------------------------------------------
def _works(cmd: list[str], tmp: Path) -> bool:
    probe = tmp / "probe.c"
    probe.write_text("#include <math.h>\nfloat f(float x);\nfloat f(float x) { return sinf(x); }\n")
    try:
        return (
            subprocess.run(
                [*cmd, "-c", str(probe), "-o", str(tmp / "probe.o")], capture_output=True, timeout=60
            ).returncode
            == 0
        )
    except (OSError, subprocess.TimeoutExpired):
        return False


CROSS = {
    "cortex-m4f": ["arm-none-eabi-gcc", "-mcpu=cortex-m4", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard", "-mthumb"],
    "m32": ["gcc", "-m32"],
    "x86-64": ["gcc"],
}


@pytest.fixture(scope="module")
def float_sources(tmp_path_factory) -> tuple[Path, list[Path]]:
    base = tmp_path_factory.mktemp("mcu")
    gen = generate_sources(load_default_model(), precision="float")  # every built-in solver
    return base, write_generated(gen, base)


@pytest.mark.parametrize("arch", list(CROSS))
def test_float_library_builds_for_an_mcu_without_double(arch: str, float_sources) -> None:
    """The float library compiles with -Wdouble-promotion -Werror for a Cortex-M4F (hard float,
    single-precision FPU only: a double operation would become a call of the soft-float runtime),
    else -m32, else x86-64; its objects call no double-precision function."""
    base, sources = float_sources
    cmd = CROSS[arch]
    if shutil.which(cmd[0]) is None:
        pytest.skip(f"{cmd[0]} is not installed (Debian: gcc-arm-none-eabi); the m32/x86-64 cases build instead")
    if not _works(cmd, base):
        pytest.skip(f"{' '.join(cmd)} cannot compile here (gcc -m32 needs gcc-multilib)")
    out = base / arch
    out.mkdir()
    nm = shutil.which("arm-none-eabi-nm") if arch == "cortex-m4f" else shutil.which("nm")
    assert nm is not None
    undefined: set[str] = set()
    for src in sources:
        obj = out / (src.stem + ".o")
        r = subprocess.run(
            [*cmd, *WARNINGS, "-O2", "-I", str(base / "include"), "-c", str(src), "-o", str(obj)],
            capture_output=True,
            text=True,
            timeout=120,
        )
        assert r.returncode == 0, r.stderr
        listing = subprocess.run([nm, "-u", str(obj)], capture_output=True, text=True, check=True, timeout=60)
        undefined |= {line.split()[-1] for line in listing.stdout.splitlines() if line.strip()}
    doubles = {u for u in undefined if u in DOUBLE_SYMBOLS or u.startswith("__aeabi_d") or u.endswith("df2")}
    assert not doubles, f"double-precision calls in the float library: {sorted(doubles)}"
    undefined.discard("_GLOBAL_OFFSET_TABLE_")  # i386 position-independent code: the linker's table, not a call
    assert undefined <= {"sinf", "cosf", "sincosf", "fabsf"}, sorted(undefined)
    assert undefined & {"sinf", "cosf", "sincosf"}, "the float library calls no float sine at all?"


# -- the command line ---------------------------------------------------------------------------------
@pytest.mark.parametrize("target", ["sim", "kinova_gen3", "mujoco"])
def test_precision_float_is_refused_by_the_double_targets(target: str, tmp_path, capsys) -> None:
    out = tmp_path / "out"
    assert gen_main(["--target", target, "--precision", "float", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert f"--precision float: the {target} target runs on double precision only" in err, err
    assert "Traceback" not in err and not out.exists()


def test_print_target_in_float_builds_and_runs(tmp_path) -> None:
    """The print project in float: its header says so, cmake builds it with warnings as errors (and
    -Wdouble-promotion for the library), and its torques are the double project's to float accuracy."""
    from codegen_support import build_project, run_main

    exes = {}
    for precision in ("double", "float"):
        out = tmp_path / precision
        assert gen_main(["--target", "print", "--precision", precision, "-o", str(out), "-q"]) == 0
        header = (out / "include" / "gen3_solvers.h").read_text()
        assert f"typedef {precision} gen3_real;" in header
        assert ("Measured error of float vs double" in header) == (precision == "float")
        if precision == "float":
            cmake = out / "CMakeLists.txt"
            cmake.write_text(
                cmake.read_text().replace("-Wall -Wextra -pedantic", "-Wall -Wextra -pedantic -Wdouble-promotion")
            )
            assert "sinf" in (out / "src" / "gen3_rne.c").read_text()
        exes[precision] = build_project(out)
    states = np.hstack([v[:50] for k, v in random_states(50).items() if k in ("q", "qd", "qdd")])
    tau_d, _ = run_main(exes["double"], states)
    tau_f, _ = run_main(exes["float"], states)
    assert tau_d.shape == tau_f.shape == (50, 7)
    scale = np.max(np.abs(tau_d))
    assert np.max(np.abs(tau_f - tau_d)) < 1e-5 * scale
    assert np.max(np.abs(tau_f - tau_d)) > 0.0  # really computed in float


def test_float_sources_have_no_double_constant_type_or_call(float_sources) -> None:
    """pycparser over every float solver: each floating constant has type float (suffix f), no
    declaration uses double, and the calls are float libm functions (a test independent of gcc's
    warnings) or the file's own functions (the full Jacobian calls its support entry point)."""
    from pycparser import c_ast, c_parser

    from test_codegen_c import _preprocessed

    class Visitor(c_ast.NodeVisitor):
        def __init__(self) -> None:
            self.constants: set[str] = set()
            self.types: set[str] = set()
            self.calls: set[str] = set()
            self.defined: set[str] = set()

        def visit_FuncDef(self, node) -> None:
            self.defined.add(node.decl.name)
            self.generic_visit(node)

        def visit_Constant(self, node) -> None:
            self.constants.add(node.type)

        def visit_IdentifierType(self, node) -> None:
            self.types.update(node.names)

        def visit_FuncCall(self, node) -> None:
            self.calls.add(node.name.name)
            self.generic_visit(node)

    base, sources = float_sources
    for src in sources:
        v = Visitor()
        v.visit(c_parser.CParser().parse(_preprocessed(src, base / "include"), filename=str(src)))
        assert "double" not in v.constants and "double" not in v.types, src.name
        assert "float" in v.types and "float" in v.constants, src.name
        assert v.calls - v.defined <= {"sinf", "cosf", "fabsf", "exsce_sincos_n"}, (src.name, v.calls)


def test_float_output_is_deterministic_and_the_ir_is_precision_independent() -> None:
    model = load_default_model()
    a = generate_sources(model, ["rne", "aba"], precision="float").files()
    b = generate_sources(model, ["rne", "aba"], precision="float").files()
    d = generate_sources(model, ["rne", "aba"]).files()
    assert a == b
    irs = [k for k in a if k.startswith("ir/")]
    assert irs and all(a[k] == d[k] for k in irs)  # precision is a code-generation option only
    assert a["src/gen3_rne.c"] != d["src/gen3_rne.c"] and "9.81f" in a["src/gen3_rne.c"]
    assert "precision: float" in a["src/gen3_rne.c"] and "precision:" not in d["src/gen3_rne.c"]
