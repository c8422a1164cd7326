"""The Jacobian's two entry points (issue 24) on the trees where they differ most: 60-joint trees whose end
frame hangs a few joints off the root (benchmarks/worst_bench.py's star and bushy families), an end frame
on the root, in both code shapes, against Pinocchio (relative 1e-9) and its ``model.supports``.

``<prefix>_jacobian_support`` writes the support's columns and leaves every other element of a NaN-filled
J as it was; ``<prefix>_jacobian`` overwrites all of it. Every other model (random trees of both shapes,
floating bases, mimic joints) gets the same checks in ``codegen_support.check_all``. One library per
shape with all the models' Jacobians, compiled once for the module.
"""

from __future__ import annotations

import ctypes
import re
import sys
from pathlib import Path

import numpy as np
import pytest

from exsce.codegen import generate_sources
from exsce.synth.solvers import default_end_frame

from codegen_support import CFLAGS, assert_close, compile_and_link, pin_oracle, random_state, write_generated

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO / "benchmarks"))
import worst_bench  # noqa: E402

sys.path.remove(str(REPO / "benchmarks"))

# (name, model, end frame or None for the default): small supports in big trees, and an empty one
CASES = [
    ("star", worst_bench.star(60, 2), None),
    ("bushy", worst_bench.bushy_tree(60, 1), None),
    ("pchain", worst_bench.prismatic_chain(12, 3), None),
]
CASES.append(("root", CASES[0][1], next(f.name for f in CASES[0][1].frames if f.body == CASES[0][1].root)))


@pytest.fixture(scope="module", params=["unrolled", "compact"])
def library(request, tmp_path_factory):
    """(shape, {case: (generated sources, CDLL)}): one shared library per shape."""
    d = tmp_path_factory.mktemp(f"jac-{request.param}")
    sources, gens = [], {}
    for name, model, end in CASES:
        gen = generate_sources(model, ["jacobian"], prefix=f"c_{name}", end_frame=end, shape=request.param)
        sources += write_generated(gen, d / name)
        gens[name] = gen
    lib = d / "libjac.so"
    includes = [f"-I{d / name / 'include'}" for name, _, _ in CASES]
    r, _ = compile_and_link(
        "gcc", [*CFLAGS, "-O1", "-shared", "-fPIC", *includes], list(map(str, sources)), str(lib), d, ["-lm"]
    )
    assert r.returncode == 0, r.stderr
    return request.param, gens, ctypes.CDLL(str(lib))


def _call(lib, function: str, q: np.ndarray, nv: int, fill: float) -> np.ndarray:
    j = np.full((6, nv), fill)
    q = np.ascontiguousarray(q, dtype=float)
    getattr(lib, function)(q.ctypes.data_as(ctypes.c_void_p), j.ctypes.data_as(ctypes.c_void_p))
    return j


@pytest.mark.parametrize("case", range(len(CASES)))
def test_support_columns_only_and_full_overwrite(library, case):
    shape, _, lib = library
    name, model, end = CASES[case]
    po = pin_oracle(model)
    frame = model.frame(end or default_end_frame(model))
    cols = po.support_columns(frame.body)
    assert len(cols) < model.nv // 2 or name == "pchain"  # the point of the case: a small support
    rng = np.random.default_rng(case)
    for _ in range(3):
        q, _, _ = random_state(model, rng)
        ref = po.frame_jacobian(q, frame.body, frame.placement)
        full = _call(lib, f"c_{name}_jacobian", q, model.nv, np.nan)
        assert not np.isnan(full).any()
        assert_close(full, ref, what=f"{shape} {name} jacobian")
        support = _call(lib, f"c_{name}_jacobian_support", q, model.nv, np.nan)
        assert np.isnan(np.delete(support, cols, axis=1)).all(), f"{shape} {name}: a non-support column written"
        assert_close(support[:, cols], ref[:, cols], what=f"{shape} {name} jacobian_support")
        # the documented use: J zeroed once, then the support entry point alone gives the whole Jacobian
        assert_close(_call(lib, f"c_{name}_jacobian_support", q, model.nv, 0.0), ref, what="zeroed once")


@pytest.mark.parametrize("case", range(len(CASES)))
def test_header_documents_the_support_contract(library, case):
    """The header declares both entry points; the support's comment states the contract and lists
    exactly Pinocchio's support columns."""
    _, gens, _ = library
    name, model, end = CASES[case]
    header = gens[name].header
    assert f"void c_{name}_jacobian(" in header and f"void c_{name}_jacobian_support(" in header
    doc = header[
        header.index(f"/* c_{name}_jacobian without clearing") : header.index(f"void c_{name}_jacobian_support(")
    ]
    assert "Fill J with zeros once; the other columns are never written" in doc
    po = pin_oracle(model)
    cols = po.support_columns(model.frame(end or default_end_frame(model)).body)
    listed = re.search(r"\(columns (.*?)\) and leaves", doc.replace("\n", " "))
    assert listed is not None
    if not cols:
        assert listed.group(1).startswith("none")
    else:
        assert [int(x.split()[0]) for x in listed.group(1).split(", ")[:12]] == cols[:12]
