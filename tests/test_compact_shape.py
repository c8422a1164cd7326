"""The code-shape choice (exsce.codegen.shapes, --code-shape) and the compact C's properties:
warning-free in gcc and clang (double and float), parseable, no heap/recursion/VLA, deterministic,
the same header as the unrolled shape, size linear in the number of joints."""

from __future__ import annotations

import dataclasses
import subprocess
import sys

import numpy as np
import pytest
from pycparser import c_parser

from exsce.cli import main
from exsce.codegen import generate_sources
from exsce.codegen.compact.tables import principal_form
from exsce.codegen.shapes import (
    CRBA_ALWAYS_UNROLLED,
    CRBA_MAX_ENTRIES,
    CRBA_MEAN_DEPTH,
    UNROLLED_UP_TO,
    choose_shape,
    crba_unrolled,
    parse_shape,
)
from exsce.errors import UsageError
from exsce.model import load_default_model
from exsce.model.index import Mimic
from test_codegen_c import _Checks, _preprocessed

from codegen_support import CFLAGS, HAND_MODELS, chain_model, compilers, write_generated


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


def _chain(n: int):
    return chain_model([{"axis": (0, 0, 1) if k % 2 else (0, 1, 0)} for k in range(n)])


def test_auto_picks_per_solver_and_size():
    small, big = _chain(7), _chain(max(UNROLLED_UP_TO.values()) + 1)
    assert {choose_shape(small, s) for s in UNROLLED_UP_TO} == {"unrolled"}
    assert {choose_shape(big, s) for s in UNROLLED_UP_TO} == {"compact"}
    mid = _chain(UNROLLED_UP_TO["crba"] + 1)
    assert choose_shape(mid, "crba") == "compact"
    assert choose_shape(mid, "crba", "unrolled") == "unrolled"
    assert choose_shape(small, "rne", {"rne": "compact"}) == "compact"
    assert choose_shape(small, "fpk", {"rne": "compact"}) == "unrolled"


def test_auto_crba_counts_the_mass_matrix_entries_not_the_joints():
    """A 30-joint tree of three 10-joint branches has 3 * 55 = 165 structurally non-zero entries in M's
    lower triangle (mean depth 5.5; a 30-joint chain: 465): its CRBA stays unrolled, the chain's and a
    17-joint chain's (153 entries, mean depth 9) not."""
    branches = [{"axis": (0, 0, 1), **({"parent": 0} if k % 10 == 0 else {})} for k in range(30)]
    tree = chain_model(branches)
    assert tree.dof == 30 and choose_shape(tree, "crba") == "unrolled"
    assert choose_shape(tree, "aba") == "compact"
    assert choose_shape(_chain(30), "crba") == "compact"
    assert choose_shape(_chain(UNROLLED_UP_TO["crba"]), "crba") == "unrolled"
    assert choose_shape(_chain(UNROLLED_UP_TO["crba"] + 1), "crba") == "compact"


@pytest.mark.parametrize(
    ("entries", "dof", "unrolled"),
    [
        (CRBA_ALWAYS_UNROLLED, 10, True),  # small: always unrolled, even a chain (mean depth 15)
        (CRBA_ALWAYS_UNROLLED + 1, 27, False),  # 151 > 5.5 * 27
        (165, 30, True),  # mean depth 5.5: just inside
        (166, 30, False),
        (CRBA_MAX_ENTRIES, 100, True),
        (CRBA_MAX_ENTRIES + 1, 100, False),  # mean depth 4.8, but too much code
    ],
)
def test_auto_crba_bounds(entries, dof, unrolled):
    assert crba_unrolled(entries, dof) is unrolled
    assert CRBA_MEAN_DEPTH == 5.5


def test_auto_jacobian_and_gravity_unrolled_up_to_45_joints():
    """Unrolled at 45 joints, compact at 46, whatever the end frame's support (above 45 both shapes clear J's
    6 x nv entries and the unrolled statements were slower: 100-joint trees with a 1-5-joint support measured
    unrolled 0.89-1.23x Pinocchio, compact 0.99x)."""
    for solver in ("jacobian", "gravity"):
        assert choose_shape(_chain(45), solver) == "unrolled" and choose_shape(_chain(46), solver) == "compact"
    short = chain_model([{"axis": (0, 0, 1), **({"parent": 0} if k == 95 else {})} for k in range(100)])
    assert choose_shape(short, "jacobian") == "compact"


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
        # the ABA of a mimic model calls the file's own static mass_matrix and bias_forces
        assert called <= {"sin", "cos", "fabs", "exsce_sincos_n", "mass_matrix", "bias_forces"}, called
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
