"""The CRBA of every code shape writes every element of M (issue 24): called on a matrix full of NaN,
the unrolled (one memset for a mass matrix with many structural zeros, one statement per zero below
that) and the compact CRBA leave exactly Pinocchio's M, on a branched tree with prismatic joints and
offsets, on a small tree and on a floating base."""

from __future__ import annotations

import ctypes
import subprocess
from pathlib import Path

import numpy as np
import pytest

from exsce.codegen import generate_sources
from exsce.codegen.emit import MEMSET_ZEROS, _cleared_ports
from exsce.ir import Port
from exsce.model.floating import with_floating_base
from exsce.model.tree import assemble_tree

from codegen_support import (
    CFLAGS,
    HAND_MODELS,
    assert_close,
    chain_model,
    compile_model,
    compilers,
    pin_oracle,
    random_state,
    write_generated,
)

_QUARTER = (np.eye(3), np.array([[0.0, -1, 0], [1, 0, 0], [0, 0, 1]]), np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]))


def _bushy(n: int, seed: int):
    """``n`` joints, each under a random earlier link (shallow, many leaves), in depth-first order as every
    loader gives them: revolute about x, y, z or a skew axis, every fifth prismatic, quarter-turn
    placements and random offsets."""
    rng = np.random.default_rng(seed)
    axes = [(1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0), (0.6, 0.0, 0.8)]
    joints = [
        {
            "parent": int(rng.integers(0, k)) if k else 0,
            "axis": axes[int(rng.integers(0, 4))],
            "type": "prismatic" if k % 5 == 4 else "revolute",
            "R": _QUARTER[int(rng.integers(0, 3))],
            "p": tuple(rng.uniform(-0.1, 0.2, size=3)),
        }
        for k in range(n)
    ]
    m = chain_model(joints, name="bushy")
    return assemble_tree(m.name, m.bodies, m.joints, m.frames, where=lambda item: ("<bushy>", item))  # depth-first


def _structural_zeros(model) -> int:
    from exsce.codegen.shape_cost import structure

    return model.dof**2 - (2 * structure(model).mass_entries - model.dof)


MODELS = {
    "bushy26": lambda: _bushy(26, 3),
    "branched": lambda: chain_model(HAND_MODELS["branched"]),
}


@pytest.fixture(scope="module")
def compiled(tmp_path_factory):
    """(model, compiled crba) per (model name, shape), each built once (crba only)."""
    cache: dict[tuple[str, str], tuple] = {}

    def get(name: str, shape: str):
        if (name, shape) not in cache:
            model = MODELS[name]() if name in MODELS else with_floating_base(_bushy(12, 5))
            d = tmp_path_factory.mktemp(f"{name}-{shape}")
            cache[name, shape] = (model, compile_model(model, Path(d), solvers=["crba"], shape=shape), d)
        return cache[name, shape]

    return get


def _crba_into_nan(cs, model, q) -> np.ndarray:
    m = np.full((model.nv, model.nv), np.nan)
    q = np.ascontiguousarray(q, dtype=float)
    getattr(cs.lib, f"{cs.prefix}_crba")(
        q.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), m.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
    )
    return m


@pytest.mark.parametrize(
    ("name", "shape"),
    [(m, s) for m in MODELS for s in ("unrolled", "compact")] + [("floating", "compact")],
)
def test_every_element_of_m_is_written(name, shape, compiled):
    model, cs, _ = compiled(name, shape)
    po, rng = pin_oracle(model), np.random.default_rng(11)
    for _ in range(6):
        q = random_state(model, rng)[0]
        m = _crba_into_nan(cs, model, q)
        assert not np.isnan(m).any(), f"{name}/{shape}: {np.isnan(m).sum()} elements of M not written"
        assert_close(m, po.crba(q), what=f"crba {name}/{shape}")
        assert_close(m, m.T, what="symmetric")


def test_unrolled_clears_a_sparse_mass_matrix_by_one_memset(compiled):
    """bushy26 has more structural zeros than MEMSET_ZEROS: one memset, then only the non-zero entries;
    the small tree keeps one statement per zero."""
    big, _, d = compiled("bushy26", "unrolled")
    assert _structural_zeros(big) >= MEMSET_ZEROS
    text = next(Path(d).glob("src/*_crba.c")).read_text()
    assert "#include <string.h>" in text and text.count("memset(M, 0, sizeof(double[26][26]));") == 1
    outputs = text.split("/* outputs */")[1]
    assert outputs.count("    M[") == big.dof**2 - _structural_zeros(big)  # the non-zero entries only
    small, _, d = compiled("branched", "unrolled")
    assert 0 < _structural_zeros(small) < MEMSET_ZEROS
    text = next(Path(d).glob("src/*_crba.c")).read_text()
    assert "memset" not in text and "string.h" not in text
    assert text.split("/* outputs */")[1].count(" = 0.0;\n") == _structural_zeros(small)


def test_memset_threshold_just_inside_and_outside():
    m = Port("M", "out", (30, 30), "joint-space-inertia")
    j = Port("J", "out", (6, 100), "jacobian")
    zeros = [("M", (0, k), None) for k in range(MEMSET_ZEROS)] + [("J", (0, k), None) for k in range(600)]
    assert _cleared_ports([m, j], zeros) == {"M"}  # never the Jacobian, whatever its zeros
    assert _cleared_ports([m, j], zeros[1:]) == set()


@pytest.mark.parametrize("compiler", compilers())
@pytest.mark.parametrize("precision", ["double", "float"])
def test_memset_path_compiles_warning_free(compiler, precision, tmp_path):
    """The unrolled CRBA with its memset, in double and float, with -Werror -pedantic and the stricter
    warnings of the compact tests (C99: string.h is included)."""
    gen = generate_sources(_bushy(26, 3), ["crba"], shape="unrolled", precision=precision)
    (src,) = write_generated(gen, tmp_path)
    assert f"memset(M, 0, sizeof({precision}[26][26]));" in src.read_text()
    flags = [*CFLAGS, "-O0", "-Wdouble-promotion", "-Wshadow", "-I", str(tmp_path / "include")]
    cmd = [compiler, *flags, "-c", str(src), "-o", str(tmp_path / "crba.o")]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
