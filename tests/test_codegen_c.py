"""Properties of the generated C: standard, warning-free, parseable, no heap/recursion/VLA, sanitizer-clean."""

from __future__ import annotations

import re
import shutil
import subprocess

import numpy as np
import pytest
from pycparser import c_ast, c_parser

from exsce.bindings.build import compile_and_link
from exsce.codegen import generate_project, generate_sources
from exsce.model import load_default_model

from codegen_support import CFLAGS, assert_close, chain_model, compile_model, compilers, pin_oracle, write_sources


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


@pytest.mark.parametrize("compiler", compilers())
@pytest.mark.parametrize("opt", ["-O0", "-O2"])
def test_compiles_warning_free(compiler, opt, gen3, tmp_path):
    sources, _ = write_sources(gen3, tmp_path)
    for src in sources:
        cmd = [compiler, *CFLAGS, opt, "-I", str(tmp_path / "include"), "-c", str(src), "-o", str(src) + ".o"]
        r = subprocess.run(cmd, capture_output=True, text=True)
        assert r.returncode == 0 and not r.stderr, r.stderr


def _preprocessed(path, include):
    text = path.read_text()
    text = re.sub(r"^#include <[^>]+>\n", "", text, flags=re.M)
    r = subprocess.run(
        ["gcc", "-E", "-P", "-nostdinc", "-I", str(include), "-"],
        input=text,
        capture_output=True,
        text=True,
        check=True,
    )
    return r.stdout


class _Checks(c_ast.NodeVisitor):
    def __init__(self):
        self.calls: list[tuple[str, str]] = []
        self.function = None
        self.array_dims: list[c_ast.Node] = []

    def visit_FuncDef(self, node):
        self.function = node.decl.name
        self.generic_visit(node)
        self.function = None

    def visit_FuncCall(self, node):
        if isinstance(node.name, c_ast.ID):
            self.calls.append((self.function, node.name.name))
        self.generic_visit(node)

    def visit_ArrayDecl(self, node):
        self.array_dims.append(node.dim)
        self.generic_visit(node)


def test_pycparser_parses_and_no_heap_recursion_vla(gen3, tmp_path):
    sources, _ = write_sources(gen3, tmp_path)
    parser = c_parser.CParser()
    for src in sources:
        ast = parser.parse(_preprocessed(src, tmp_path / "include"), filename=str(src))
        checks = _Checks()
        checks.visit(ast)
        called = {name for _, name in checks.calls}
        # the Jacobian calls its support entry point (exsce.codegen.jacobian_entry)
        assert called <= {"sin", "cos", "fabs", "exsce_sincos_n", "gen3_jacobian_support"}, called
        assert not any(fn == name for fn, name in checks.calls), "recursion"
        assert all(isinstance(d, c_ast.Constant) for d in checks.array_dims), "VLA or unsized array"
        text = src.read_text()
        for word in ("malloc", "calloc", "realloc", "free(", "alloca"):
            assert word not in text


def test_structural_zeros_exploited(gen3):
    gen = generate_sources(gen3, ["rne", "fpk"])
    rne = gen.functions["rne"]
    # one sine and one cosine per revolute joint at most, and no multiplications by 0 or 1
    assert rne.sincos <= 2 * gen3.dof
    for fn in gen.functions.values():
        assert not re.search(r"[^.\w]0\.0 \*|\* 0\.0[^\d]|[^.\w]1\.0 \*|\* 1\.0[^\d]", fn.source)
    assert rne.statements < 400


def test_deterministic_output(gen3, tmp_path):
    a = generate_project(gen3, "rne", "print", tmp_path / "a")
    b = generate_project(gen3, "rne", "print", tmp_path / "b")
    assert [p.relative_to(tmp_path / "a") for p in a] == [p.relative_to(tmp_path / "b") for p in b]
    for pa, pb in zip(a, b, strict=True):
        assert pa.read_bytes() == pb.read_bytes(), pa.name
    text = (tmp_path / "a" / "src" / "gen3_rne.c").read_text()
    assert "uuid" not in text and "joint_4" in text  # names come from the model


ALL_SOLVERS_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include "gen3_solvers.h"
#define N GEN3_DOF
#define B GEN3_NUM_BODIES
static double rnd(void) { return 6.0 * rand() / (double)RAND_MAX - 3.0; }
int main(void)
{
    double q[N], qd[N], qdd[N], tau[N], out[N], pose[B][12], frame[12], tw[B][6], acc[B][6];
    double fext[B][6], M[N][N], J[6][N], sum = 0.0;
    int k, i, j;
    srand(5);
    for (k = 0; k < 50; ++k) {
        for (i = 0; i < N; ++i) { q[i] = rnd(); qd[i] = rnd(); qdd[i] = rnd(); }
        for (i = 0; i < B; ++i) for (j = 0; j < 6; ++j) fext[i][j] = rnd();
        gen3_fpk(q, pose, frame);
        gen3_fvk(q, qd, tw);
        gen3_fak(q, qd, qdd, acc);
        gen3_rne(q, qd, qdd, tau);
        gen3_rne_fext(q, qd, qdd, (const double (*)[6])fext, out);
        gen3_gravity(q, out);
        gen3_aba(q, qd, tau, out);
        gen3_crba(q, M);
        gen3_jacobian(q, J);
        gen3_controller(q, qd, &gen3_controller_setpoint_default, &gen3_controller_params_default, out);
        for (i = 0; i < N; ++i) sum += out[i] + M[i][i] + J[0][i] + frame[i % 12] + tw[B - 1][i % 6] + acc[0][i % 6];
    }
    printf("%.17g\n", sum);
    return 0;
}
"""


def test_sanitizers_clean_on_every_solver(gen3, tmp_path):
    """All generated solvers of the Gen3 under AddressSanitizer and UBSan, on random states."""
    paths = generate_project(gen3, "rne", "sim", tmp_path, controller="cartesian-damping")
    sources = [str(p) for p in paths if p.suffix == ".c" and p.parent.name == "src"]
    (tmp_path / "driver.c").write_text(ALL_SOLVERS_DRIVER)
    exe = tmp_path / "all_asan"
    sanitize = ["-g", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"]
    flags = [*CFLAGS, *sanitize, "-I", str(tmp_path / "include")]
    r, _ = compile_and_link("gcc", flags, [str(tmp_path / "driver.c"), *sources], str(exe), tmp_path, ["-lm"])
    assert r.returncode == 0, r.stderr
    r = subprocess.run([str(exe)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "runtime error" not in r.stderr and "AddressSanitizer" not in r.stderr
    assert np.isfinite(float(r.stdout))


def test_generated_code_grows_linearly_with_the_joints():
    """Straight-line size, not time (timing belongs to benchmarks/): 4x the joints, about 4x the code."""
    sizes = {}
    for n in (25, 100):
        model = chain_model([{"axis": (0.0, 1.0, 0.0) if k % 2 else (0.0, 0.0, 1.0)} for k in range(n)])
        gen = generate_sources(model, ["rne", "fpk"], shape="unrolled")
        sizes[n] = sum(f.statements for f in gen.functions.values())
    assert 3.5 * sizes[25] < sizes[100] < 4.5 * sizes[25]


@pytest.mark.parametrize("compiler", compilers())
@pytest.mark.parametrize("solver", ["rne", "fpk", "gravity"])
def test_print_main_compiles_warning_free(compiler, solver, tmp_path):
    model = chain_model([{"axis": (0, 0, 1)}, {"type": "prismatic", "axis": (1, 0, 0)}])
    paths = generate_project(model, solver, "print", tmp_path)
    sources = [str(p) for p in paths if p.suffix == ".c"]
    cmd = [compiler, *CFLAGS, "-O2", "-I", str(tmp_path / "include"), *sources, "-o", str(tmp_path / "main"), "-lm"]
    r = subprocess.run(cmd, capture_output=True, text=True)
    assert r.returncode == 0 and not r.stderr, r.stderr
    r = subprocess.run([str(tmp_path / "main")], input="", capture_output=True, text=True, check=True)
    assert len(r.stdout.split()) == (12 if solver == "fpk" else 2)


def test_batched_sincos_accuracy(tmp_path):
    from codegen_support import compile_model

    model = chain_model([{"axis": (0, 0, 1), "p": (0.0, 0.0, 0.0)}])
    cs = compile_model(model, tmp_path)
    rng = np.random.default_rng(7)
    angles = np.concatenate(
        [
            rng.uniform(-4.0, 4.0, 2000),
            rng.uniform(-1e5, 1e5, 500),
            [0.0, -0.0, np.pi / 4, np.pi / 2, -np.pi, 3 * np.pi / 2, 1e5, 1e5 + 1, -3e7, 1e300],
            np.arange(-40, 41) * (np.pi / 4),
        ]
    )
    for a in angles:
        body, _ = cs.fpk([a])
        c, s = body[0][0], body[0][1]  # first column of Rz: (cos, sin, 0)
        assert abs(c - np.cos(a)) <= 4e-16 and abs(s - np.sin(a)) <= 4e-16, a
    body, _ = cs.fpk([np.nan])
    assert np.isnan(body[0][0]) and np.isnan(body[0][1])


def test_libm_trig_variant(tmp_path):
    from codegen_support import compile_model, pin_oracle

    model = chain_model([{"axis": (0, 0, 1)}, {"axis": (0.6, 0.0, 0.8), "p": (0.1, 0.2, 0.3)}])
    gen = generate_sources(model, ["rne"], trig="libm")
    assert "exsce_sincos_n" not in gen.functions["rne"].source
    cs = compile_model(model, tmp_path, trig="libm")
    po = pin_oracle(model)
    q, qd, qdd = np.array([[0.3, -1.2], [0.5, 0.1], [-0.2, 0.9]])
    np.testing.assert_allclose(cs.rne(q, qd, qdd), po.rne(q, qd, qdd), rtol=1e-12, atol=1e-12)


CXX_MAIN = r"""
#include <cstdio>
#include "gen3_solvers.h"

int main()
{
    const double q[GEN3_DOF] = {0.1, -0.4, 0.3, 1.2, -0.2, 0.5, 0.7};
    const double qd[GEN3_DOF] = {0.2, 0.1, -0.3, 0.4, 0.0, -0.1, 0.2};
    const double qdd[GEN3_DOF] = {1.0, -0.5, 0.3, 0.0, 0.2, 0.1, -0.4};
    double tau[GEN3_DOF], g[GEN3_DOF], m[GEN3_DOF][GEN3_DOF], body[GEN3_NUM_BODIES][12], end[12];
    gen3_rne(q, qd, qdd, tau);
    gen3_gravity(q, g);
    gen3_crba(q, m);
    gen3_fpk(q, body, end);
    for (int i = 0; i < GEN3_DOF; i++) std::printf("%.17g %.17g %.17g\n", tau[i], g[i], m[i][i]);
    std::printf("%.17g %.17g %.17g\n", end[9], end[10], end[11]);
    return 0;
}
"""


@pytest.mark.skipif(not shutil.which("g++"), reason="needs g++")
def test_header_is_usable_from_cxx(gen3, tmp_path):
    """A C++11 translation unit includes the header (strict flags) and calls the C library."""
    compiled = compile_model(gen3, tmp_path)  # the C library, gcc -std=c99 (restrict static kept)
    header = (tmp_path / "include" / "gen3_solvers.h").read_text()
    prototypes = [line for line in header.splitlines() if line.startswith("void ")]
    # nine solvers and the Jacobian's support entry point; they use the macros
    assert len(prototypes) == 10 and not any("restrict" in p for p in prototypes)
    src = tmp_path / "use.cpp"
    src.write_text(CXX_MAIN)
    exe = tmp_path / "use"
    for std in ("-std=c++11", "-std=c++17"):
        cmd = ["g++", std, "-Wall", "-Wextra", "-Werror", "-pedantic", "-I", str(tmp_path / "include"), str(src)]
        cmd += ["-o", str(exe), f"-L{tmp_path}", "-lgen3", f"-Wl,-rpath,{tmp_path}"]
        r = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
        assert r.returncode == 0 and not r.stderr, r.stderr
    assert compiled.prefix == "gen3"
    out = subprocess.run([str(exe)], capture_output=True, text=True, check=True, timeout=30).stdout
    rows = np.array([[float(x) for x in line.split()] for line in out.splitlines()])
    q = np.array([0.1, -0.4, 0.3, 1.2, -0.2, 0.5, 0.7])
    qd = np.array([0.2, 0.1, -0.3, 0.4, 0.0, -0.1, 0.2])
    qdd = np.array([1.0, -0.5, 0.3, 0.0, 0.2, 0.1, -0.4])
    po = pin_oracle(gen3)
    assert_close(rows[:7, 0], po.rne(q, qd, qdd), what="rne from C++")
    assert_close(rows[:7, 1], po.rne(q, np.zeros(7), np.zeros(7)), what="gravity from C++")
    assert_close(rows[:7, 2], np.diag(po.crba(q)), what="crba diagonal from C++")
    assert_close(rows[7], po.body_poses(q)[-1][:3, 3], what="end body position from C++")
