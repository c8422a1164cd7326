"""The code-shape choice (exsce.codegen.shapes, --code-shape) and the compact C's properties:
warning-free in gcc and clang (double and float), parseable, no heap/recursion/VLA, deterministic,
the same header as the unrolled shape, size linear in the number of joints."""

from __future__ import annotations

import dataclasses
import importlib
import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from pycparser import c_parser

from exsce.cli import main
from exsce.codegen import generate_sources, model_prefix, shape_cost
from exsce.codegen.compact.tables import principal_form
from exsce.codegen.shape_cost import (
    CRBA_ALWAYS_UNROLLED,
    CRBA_MAX_ENTRIES,
    CRBA_MEAN_DEPTH,
    UNROLLED_MAX_DOF,
    UNROLLED_MAX_SUPPORT,
    crba_unrolled,
    structure,
)
from exsce.codegen.shapes import choose_shape, parse_shape
from exsce.errors import UsageError
from exsce.model import load_default_model
from exsce.model.index import Mimic
from exsce.synth.solvers import SOLVERS
from test_codegen_c import _Checks, _preprocessed

from codegen_support import CFLAGS, HAND_MODELS, chain_model, compilers, write_generated


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


REPO = Path(__file__).resolve().parents[1]


def _bench_module(name: str):
    sys.path.insert(0, str(REPO / "benchmarks"))
    try:
        return importlib.import_module(name)
    finally:
        sys.path.remove(str(REPO / "benchmarks"))


def _chain(n: int):
    return chain_model([{"axis": (0, 0, 1) if k % 2 else (0, 1, 0)} for k in range(n)])


def test_auto_picks_per_solver_and_size():
    """Unrolled everywhere below the calibration's 10 joints, compact above 45 (but the Jacobian, capped by
    its support); requests win."""
    small, big = _chain(9), _chain(UNROLLED_MAX_DOF + 1)
    assert {choose_shape(small, s) for s in SOLVERS} == {"unrolled"}
    assert {choose_shape(big, s) for s in SOLVERS if s != "jacobian"} == {"compact"}
    assert choose_shape(big, "jacobian") == "unrolled"
    assert choose_shape(big, "crba", "unrolled") == "unrolled"
    assert choose_shape(small, "rne", {"rne": "compact"}) == "compact"
    assert choose_shape(small, "fpk", {"rne": "compact"}) == "unrolled"


def test_auto_crba_goes_by_the_mass_matrix_entries_not_the_joints():
    """A 30-joint tree of three 10-joint branches has 3 * 55 = 165 structurally non-zero entries in M's
    lower triangle (mean depth 5.5; a 30-joint chain: 465): its CRBA stays unrolled, the chain's and a
    14-joint chain's (105 entries, mean depth 7.5) not; a 13-joint chain's (91) is."""
    branches = [{"axis": (0, 0, 1), **({"parent": 0} if k % 10 == 0 else {})} for k in range(30)]
    tree = chain_model(branches)
    assert tree.dof == 30 and structure(tree).mass_entries == 165 and structure(_chain(30)).mass_entries == 465
    assert choose_shape(tree, "crba") == "unrolled"
    assert choose_shape(_chain(30), "crba") == "compact"
    assert choose_shape(_chain(13), "crba") == "unrolled" and choose_shape(_chain(14), "crba") == "compact"


def test_auto_jacobian_goes_by_the_joints_that_move_its_end_frame():
    """The unrolled Jacobian visits only the end frame's support (J's other columns are cleared by one loop):
    unrolled up to 100 joints moving the end frame whatever the model's size, compact above; the support is
    the end frame's the generator is given; gravity by the model's joints, unrolled at 45, compact at 46."""
    chain = _chain(UNROLLED_MAX_SUPPORT + 1)
    frames = [b.reference_frame for b in chain.bodies]  # bodies[k] is moved by k joints
    assert structure(chain, frames[101]).end_depth == 101 and structure(chain, frames[100]).end_depth == 100
    assert choose_shape(chain, "jacobian", end_frame=frames[100]) == "unrolled"
    assert choose_shape(chain, "jacobian") == "compact" == choose_shape(chain, "jacobian", end_frame=frames[101])
    big = chain_model([{"axis": (0, 0, 1), **({"parent": 0} if k == 195 else {})} for k in range(200)])
    assert structure(big).end_depth == 5 and choose_shape(big, "jacobian") == "unrolled"
    assert choose_shape(_chain(45), "gravity") == "unrolled" and choose_shape(_chain(46), "gravity") == "compact"
    assert structure(chain, "no-such-frame").end_depth == chain.dof  # the solver reports the frame


def test_auto_keeps_the_unrolled_build_within_its_budget():
    """The unrolled ABA is predicted faster on a 25-joint chain but to build for longer than the budget
    (the calibration's chains of 20 and 30 joints: 4.6 and 6.9 s at -O3): compact; a budget just above its
    prediction: unrolled."""
    s = structure(_chain(25))
    assert shape_cost.predicted_ns(s, "aba", "unrolled") < shape_cost.predicted_ns(s, "aba", "compact")
    build = shape_cost.predicted_build_s(s, "aba")
    assert build > shape_cost.BUILD_BUDGET_S and not shape_cost.unrolled_pays(s, "aba")

    def shifted(by: float) -> shape_cost.Tables:  # the ABA's predicted build moved to the budget + by
        c = shape_cost.BUILD_S["aba"]
        return shape_cost.RUN_NS, {**shape_cost.BUILD_S, "aba": (c[0] - build + shape_cost.BUILD_BUDGET_S + by, *c[1:])}

    assert shape_cost.unrolled_pays(s, "aba", shifted(-1e-9))
    assert not shape_cost.unrolled_pays(s, "aba", shifted(1e-9))


def test_the_cost_model_is_the_fit_of_the_committed_calibration():
    """shape_cost's tables are what benchmarks/fit_shape_cost.py fits from benchmarks/data (so that the
    model can be refitted from a new calibration run and nobody tunes a coefficient by hand), and on those
    models auto (judged by fits that leave the model out) never lands more than 1.8x slower than the faster
    shape."""
    fit = _bench_module("fit_shape_cost")
    assert fit.main(["--check"]) == 0
    scores = fit.evaluate(json.loads(fit.DATA.read_text())["rows"], dict.fromkeys(SOLVERS, 30))
    assert max(v["worst_slowdown"] for v in scores.values()) < 1.8, scores


@pytest.mark.parametrize(
    ("entries", "dof", "unrolled"),
    [
        (CRBA_ALWAYS_UNROLLED, 15, True),  # small: always unrolled, even deep (mean depth 6.7)
        (CRBA_ALWAYS_UNROLLED + 1, 15, False),  # 101 > 5.5 * 15
        (165, 30, True),  # mean depth 5.5: just inside
        (166, 30, False),
        (CRBA_MAX_ENTRIES, 100, True),
        (CRBA_MAX_ENTRIES + 1, 100, False),  # mean depth 4.8, but too much code
    ],
)
def test_auto_crba_bounds(entries, dof, unrolled):
    assert crba_unrolled(entries, dof) is unrolled
    assert CRBA_MEAN_DEPTH == 5.5


def test_floating_and_mimic_force_compact():
    base = chain_model(HAND_MODELS["rrp"])
    mimic = dataclasses.replace(base.joints[1], mimic=Mimic(base.joints[0].name, 2.0, 0.1))
    model = dataclasses.replace(base, joints=(base.joints[0], mimic, *base.joints[2:]))
    assert choose_shape(model, "rne") == "compact"
    with pytest.raises(UsageError, match="unrolled code shape does not support mimic joints"):
        choose_shape(model, "rne", "unrolled")


@pytest.mark.parametrize(
    "text, problem",
    [
        ("fast", "unknown shape 'fast'"),
        ("rne=fast", "unknown shape 'fast' for rne"),
        ("nosuch=compact", "unknown solver 'nosuch'"),
        ("rne", "unknown shape 'rne'"),
        ("rne=compact,rne=unrolled", "rne is given twice"),
        ("rne=", "is not SOLVER=SHAPE"),
    ],
)
def test_bad_code_shape_values_are_named(text, problem):
    with pytest.raises(UsageError, match=problem):
        parse_shape(text)


def test_cli_bad_code_shape_exits_2(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["generate", "--target", "print", "--code-shape", "crba=fast", "-o", str(out)]) == 2
    err = capsys.readouterr().err
    assert "--code-shape: unknown shape 'fast' for crba" in err and "Traceback" not in err
    assert not out.exists()


def test_cli_code_shape_pairs(tmp_path):
    out = tmp_path / "out"
    r = subprocess.run(
        [
            sys.executable,
            "-m",
            "exsce.cli",
            "generate",
            "--target",
            "print",
            "--code-shape",
            "rne=compact",
            "-o",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0, r.stderr
    assert "code shape: compact" in (out / "src" / "gen3_rne.c").read_text()
    assert "code shape: compact" not in (out / "src" / "gen3_fpk.c").read_text()
    assert not (out / "ir" / "gen3_rne.ir.json").exists() and (out / "ir" / "gen3_fpk.ir.json").exists()


def test_same_header_deterministic_and_linear(gen3):
    compact = generate_sources(gen3, shape="compact")
    assert compact.header == generate_sources(gen3, shape="unrolled").header
    assert compact.files() == generate_sources(gen3, shape="compact").files()
    for fn in compact.functions.values():
        assert fn.algorithm.parameters["code-shape"] == "compact" and not fn.algorithm.schedule
    sizes = {
        n: sum(len(f.source) for f in generate_sources(_chain(n), shape="compact").functions.values())
        for n in (20, 40, 80)
    }
    # one table row per joint and body: the increments per joint are equal
    assert abs((sizes[80] - sizes[40]) / 40 - (sizes[40] - sizes[20]) / 20) < 0.05 * (sizes[40] - sizes[20]) / 20


def _floating_mimic():
    from exsce.model.floating import with_floating_base

    base = chain_model(HAND_MODELS["offsets-and-fixed"])
    mimic = dataclasses.replace(base.joints[2], mimic=Mimic(base.joints[0].name, 2.0, 0.1))
    return with_floating_base(dataclasses.replace(base, joints=(*base.joints[:2], mimic, *base.joints[3:])))


@pytest.mark.parametrize("compiler", compilers())
@pytest.mark.parametrize(
    "which, precision, trig",
    [("fixed", "double", "batch"), ("floating", "float", "libm"), ("floating-mimic", "double", "batch")],
)
def test_compact_compiles_warning_free(compiler, which, precision, trig, tmp_path):
    from exsce.model.floating import with_floating_base

    model = chain_model(HAND_MODELS["offsets-and-fixed"])
    model = {"fixed": model, "floating": with_floating_base(model), "floating-mimic": _floating_mimic()}[which]
    sources = write_generated(generate_sources(model, shape="compact", precision=precision, trig=trig), tmp_path)
    cmd = [compiler, *CFLAGS, "-O2", "-Wdouble-promotion", "-Wshadow", "-I", str(tmp_path / "include"), "-c"]
    r = subprocess.run([*cmd, *map(str, sources)], capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 0 and not r.stderr, r.stderr


@pytest.mark.parametrize("which", ["gen3", "floating-mimic"])
def test_compact_pycparser_no_heap_recursion_vla(which, gen3, tmp_path):
    from exsce.model.floating import with_floating_base

    model = gen3
    if which == "floating-mimic":
        base = chain_model(HAND_MODELS["rrp"])
        mimic = dataclasses.replace(base.joints[1], mimic=Mimic(base.joints[0].name, 2.0, 0.1))
        model = with_floating_base(dataclasses.replace(base, joints=(base.joints[0], mimic, *base.joints[2:])))
    sources = write_generated(generate_sources(model, shape="compact", trig="batch"), tmp_path)
    parser = c_parser.CParser()
    for src in sources:
        ast = parser.parse(_preprocessed(src, tmp_path / "include"), filename=str(src))
        checks = _Checks()
        checks.visit(ast)
        called = {name for _, name in checks.calls}
        # the ABA of a mimic model calls the file's own static mass_matrix and bias_forces, the Jacobian
        # its support entry point (exsce.codegen.jacobian_entry)
        own = {"mass_matrix", "bias_forces", f"{model_prefix(model)}_jacobian_support"}
        assert called <= {"sin", "cos", "fabs", "exsce_sincos_n", *own}, called
        assert not any(fn == name for fn, name in checks.calls), "recursion"
        assert all(type(d).__name__ == "Constant" for d in checks.array_dims), "VLA or unsized array"
        for word in ("malloc", "calloc", "realloc", "free(", "alloca"):
            assert word not in src.read_text()


@pytest.mark.parametrize("name", ["gen3", "branched", "offsets-and-fixed"])
def test_compact_ports_are_the_synthesized_ones(name, gen3):
    from exsce.codegen.compact.ports import compact_signature_algorithm
    from exsce.synth.solvers import SOLVERS, synthesize_solver

    model = gen3 if name == "gen3" else chain_model(HAND_MODELS[name])
    for solver in SOLVERS:
        full = synthesize_solver(model, solver, prefix="p", gravity=(1.0, 2.0, -9.0))
        light = compact_signature_algorithm(model, solver, prefix="p", gravity=(1.0, 2.0, -9.0))
        assert (light.name, light.solver, light.model, light.ports) == (full.name, full.solver, full.model, full.ports)
        assert light.parameters == {**full.parameters, "code-shape": "compact"}


def test_print_target_of_a_floating_model_reads_nq_positions(tmp_path):
    """The print main of a floating-base model reads q (nq = nv + 1 numbers), qd and qdd (nv each)."""
    import numpy as np

    from exsce.codegen import generate_project
    from exsce.model.floating import with_floating_base

    from codegen_support import assert_close, build_project, pin_oracle, random_state, run_main

    model = with_floating_base(chain_model(HAND_MODELS["rrp"]))
    generate_project(model, "rne", "print", tmp_path)
    q, qd, qdd = random_state(model, np.random.default_rng(5))
    out, _ = run_main(build_project(tmp_path), np.r_[q, qd, qdd][None, :])
    assert_close(out[0], pin_oracle(model).rne(q, qd, qdd), what="print rne")


def _principal(m: float, c, ic: np.ndarray) -> list[float]:
    """principal_form of the inertia with centre of mass ``c`` and rotational inertia ``ic`` about it."""
    c = np.asarray(c, dtype=float)
    io = ic + m * (c @ c * np.eye(3) - np.outer(c, c))
    return principal_form(m, tuple(m * c), (io[0, 0], io[0, 1], io[0, 2], io[1, 1], io[1, 2], io[2, 2]))


@pytest.mark.parametrize("moments", [(0.1, 0.2, 0.35), (0.1, 0.3, 0.3), (0.2, 0.2, 0.5), (0.4, 0.4, 0.4)])
def test_principal_form_of_the_compact_crba_rebuilds_the_inertia(moments):
    """The compact CRBA's table: m, c, a, v, w with I_c = a 1 + v vᵀ + w wᵀ, for distinct moments and for
    symmetric bodies (two or three equal moments), rotated arbitrarily."""
    rng = np.random.default_rng(5)
    for _ in range(5):
        r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
        ic = r @ np.diag(moments) @ r.T
        m, c = 2.5, rng.uniform(-0.3, 0.3, 3)
        f = _principal(m, c, ic)
        a, v, w = f[4], np.array(f[5:8]), np.array(f[8:11])
        assert f[0] == m and np.allclose(f[1:4], c, atol=1e-15)
        assert np.allclose(a * np.eye(3) + np.outer(v, v) + np.outer(w, w), ic, atol=1e-13)
        assert abs(a - min(moments)) < 1e-13 and abs(v @ w) < 1e-13


def test_principal_form_is_canonical_for_symmetric_bodies():
    """Generated files do not depend on which eigenvectors LAPACK returns: signs are fixed (largest
    component positive) and a plane of equal moments gets the basis built from the axis of the smallest
    one: for diag(1, 2, 2) that axis is x, the plane's first vector the unit axis least along x (y), then
    x × y = z."""
    f = _principal(1.0, (0.0, 0.0, 0.0), np.diag([1.0, 2.0, 2.0]))
    assert f == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0]
    g = _principal(1.0, (0.0, 0.0, 0.0), np.diag([3.0, 1.0, 2.0]))  # axes z (excess 1), x (excess 2)
    assert g[4] == 1.0 and g[5:8] == [0.0, 0.0, 1.0] and np.allclose(g[8:11], [np.sqrt(2.0), 0.0, 0.0])


def test_principal_form_does_not_depend_on_the_eigenvectors_returned():
    """One symmetric body written through different rotations about its symmetry axis (the same matrix,
    other rounding, so LAPACK returns other axes in the plane of equal moments) gives the same table."""
    rng = np.random.default_rng(11)
    r, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    forms = []
    for theta in (0.0, 0.4, 1.3, 2.9):
        spin = np.array([[1, 0, 0], [0, np.cos(theta), -np.sin(theta)], [0, np.sin(theta), np.cos(theta)]])
        rr = r @ spin @ np.diag([1.0, -1.0, -1.0] if theta > 1 else [1.0, 1.0, 1.0])
        forms.append(np.array(_principal(1.5, (0.1, 0.0, -0.2), rr @ np.diag([0.1, 0.3, 0.3]) @ rr.T)))
    for f in forms[1:]:
        assert np.allclose(f, forms[0], atol=1e-9), (f, forms[0])
