"""Batch calls of the Python bindings on lane functions and threads (exsce.codegen.lanes,
exsce.bindings.wrappers, SolverLibrary.call): a batch equals the one-state calls bit for bit, whatever
its size around the lane width and however it is split over threads; Pinocchio to 1e-9 on random
trees; a compact-shape model keeps its loop of one-state calls; bad ``threads`` values are errors."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import exsce
from exsce.bindings import library
from exsce.codegen.lanes import LANES, lane_name
from exsce.model import load_default_model
from exsce.model.dynamics_check import singular_joints

from codegen_support import assert_close, chain_model, pin_oracle, random_state
from strategies import floating_models, robot_models

W = LANES
#: just inside and outside a block of lanes, none, one, and blocks plus a remainder
SIZES = (0, 1, W - 1, W, W + 1, 2 * W + 3)
SOLVERS = ("rne", "aba", "crba", "jacobian", "fpk", "gravity", "rne_fext", "fvk", "fak")


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("batch-cache")


@pytest.fixture(scope="module")
def gen3_lib(cache):
    return exsce.compile(load_default_model(), SOLVERS, cache_dir=cache)


@pytest.fixture
def split_small(monkeypatch):
    """Split every batch of at least one state per thread (the default keeps small batches whole)."""
    monkeypatch.setattr(library, "MIN_STATES_PER_THREAD", 1)


def random_inputs(lib, solver: str, n: int, rng) -> list[np.ndarray]:
    return [rng.uniform(-2.0, 2.0, size=(n, *shape)) for shape in lib.info(solver).input_shapes]


def assert_rows_are_single_states(lib, solver: str, inputs: list[np.ndarray], threads: int | None) -> None:
    """``lib.call(solver, batch)`` row k is ``lib.call(solver, state k)``, bit for bit (NaN as NaN)."""
    batch = lib.call(solver, *inputs, threads=threads)
    n = inputs[0].shape[0]
    for out, shape in zip(batch, lib.info(solver).output_shapes, strict=True):
        assert out.shape == (n, *shape), solver
    for k in range(n):
        one = lib.call(solver, *(x[k] for x in inputs))
        for a, b in zip(one, batch, strict=True):
            assert np.array_equal(a, b[k], equal_nan=True), f"{solver}: state {k} of {n}, threads={threads}"


# -- the same bits as one state at a time ------------------------------------------------------------
@pytest.mark.parametrize("threads", [1, 2, 3])
def test_gen3_batches_equal_single_states_bit_for_bit(gen3_lib, threads, split_small):
    rng = np.random.default_rng(threads)
    for n in SIZES:
        for solver in SOLVERS:
            assert_rows_are_single_states(gen3_lib, solver, random_inputs(gen3_lib, solver, n, rng), threads)


def test_large_batches_on_the_default_threads(gen3_lib):
    """Above MIN_STATES_PER_THREAD per thread a batch is split (threads=None: the free cores), with the
    bits of one thread, which are those of one state at a time."""
    n = 2 * library.MIN_STATES_PER_THREAD + W + 3
    assert library.split(n, 2)[0] == 2 and library.split(n - W - 4, 2)[0] == 1
    rng = np.random.default_rng(5)
    for solver in ("rne", "aba", "crba", "jacobian"):
        inputs = random_inputs(gen3_lib, solver, n, rng)
        ref = gen3_lib.call(solver, *inputs, threads=1)
        for threads in (None, 2, 3):
            got = gen3_lib.call(solver, *inputs, threads=threads)
            assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True)), (solver, threads)
    inputs = random_inputs(gen3_lib, "rne", n, rng)
    batch = gen3_lib.rne(*inputs, threads=2)
    for k in (0, W - 1, n // 2 - 1, n // 2, n - W - 3, n - 1):
        assert np.array_equal(batch[k], gen3_lib.rne(*(x[k] for x in inputs)))


def test_angles_outside_the_sine_polynomial_go_through_the_one_state_function(gen3_lib):
    """A block with a joint angle beyond 1e5 rad (or NaN, or infinite) is computed one state at a time
    (the one-state function then uses libm for that state): still the one-state bits, in every block."""
    rng = np.random.default_rng(9)
    n = 3 * W
    for solver in ("rne", "aba", "crba", "jacobian", "fpk"):
        inputs = random_inputs(gen3_lib, solver, n, rng)
        q = inputs[0]
        q[3, 2] = 2.5e5  # first block
        q[W + 1, 5] = np.nan  # second block
        q[2 * W + 7, 1] = -np.inf  # third block
        assert_rows_are_single_states(gen3_lib, solver, inputs, 1)


def test_split_chunks_are_whole_blocks(monkeypatch):
    monkeypatch.setattr(library, "MIN_STATES_PER_THREAD", 1)
    for n in range(0, 5 * W + 2):
        for threads in (1, 2, 3, 4, 7):
            used, chunks = library.split(n, threads)
            assert 1 <= used <= max(1, min(threads, len(chunks)))
            assert sum(c for _, c in chunks) == n
            assert [s for s, _ in chunks] == [sum(c for _, c in chunks[:k]) for k in range(len(chunks))]
            assert all(c % W == 0 and c > 0 for _, c in chunks[:-1]), (n, threads, chunks)
    monkeypatch.setattr(library, "MIN_STATES_PER_THREAD", 512)
    assert library.split(1023, 8) == (1, [(0, 1023)])
    used, chunks = library.split(10_000, 2)
    share = -(-10_000 // (2 * library.CHUNKS_PER_THREAD))  # states per chunk, rounded up to whole blocks
    step = -(-share // W) * W
    assert used == 2 and len(chunks) == 2 * library.CHUNKS_PER_THREAD and chunks[1] == (step, step)
    assert library.CHUNKS_PER_THREAD != 2 or step == 2504


def test_default_threads_are_the_free_cores(monkeypatch):
    monkeypatch.setattr(library, "cores", lambda: 4)
    for load, threads in ((0.0, 4), (0.9, 4), (1.2, 3), (2.5, 2), (3.99, 1), (12.0, 1)):
        monkeypatch.setattr(library.os, "getloadavg", lambda load=load: (load, load, load))
        assert library.default_threads() == threads, load
    monkeypatch.delattr(library.os, "getloadavg")
    assert library.default_threads() == 4


def test_bad_threads_are_clear_errors(gen3_lib):
    q = np.zeros((4, 7))
    for bad in (0, -1, 2.5, True, "2", [2]):
        with pytest.raises(ValueError, match=r"threads must be None \(every core\) or a positive integer, not"):
            gen3_lib.rne(q, q, q, threads=bad)
        with pytest.raises(ValueError, match="threads must be"):
            gen3_lib.crba(q[0], threads=bad)  # one state: checked too
    assert gen3_lib.rne(q, q, q, threads=64).shape == (4, 7)  # more threads than states is fine


# -- random trees ----------------------------------------------------------------------------------
@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(
    model=robot_models(min_joints=1, max_joints=9, offsets=True),
    n=st.sampled_from(SIZES[1:]),
    threads=st.integers(1, 3),
    seed=st.integers(0, 2**32 - 1),
)
def test_random_trees_batches_equal_single_states_and_pinocchio(model, n, threads, seed, cache):
    pytest.importorskip("pinocchio")
    assume(model.dof > 0 and not singular_joints(model))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(library, "MIN_STATES_PER_THREAD", 1)
        check_random_tree(model, n, threads, seed, cache)


def check_random_tree(model, n: int, threads: int, seed: int, cache: Path) -> None:
    lib = exsce.compile(model, ("rne", "aba", "crba", "jacobian", "fpk"), cache_dir=cache)
    assert {f"{lane_name(lib.info(s).function)}.c" for s in lib.solvers} <= {
        p.name for p in (lib.path.parent / "src").iterdir()
    }
    rng = np.random.default_rng(seed)
    for solver in lib.solvers:
        assert_rows_are_single_states(lib, solver, random_inputs(lib, solver, n, rng), threads)
    po = pin_oracle(model)
    q, qd, x = rng.uniform(-2.0, 2.0, size=(3, n, model.dof))
    tau, qdd, m = lib.rne(q, qd, x, threads=threads), lib.aba(q, qd, x, threads=threads), lib.crba(q, threads=threads)
    for k in range(n):
        assert_close(tau[k], po.rne(q[k], qd[k], x[k]), 1e-9, what=f"rne, state {k}")
        assert_close(qdd[k], po.aba(q[k], qd[k], x[k]), 1e-9, what=f"aba, state {k}")
        assert_close(m[k], po.crba(q[k]), 1e-9, what=f"crba, state {k}")


@settings(max_examples=2, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=floating_models(min_joints=1, max_joints=4), seed=st.integers(0, 2**32 - 1))
def test_compact_shape_keeps_its_loop_of_single_states(model, seed, cache):
    """A floating base is compact-shaped: no lane function, and its batches still equal one state at a time."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(library, "MIN_STATES_PER_THREAD", 1)
        check_compact(model, seed, cache)


def check_compact(model, seed: int, cache: Path) -> None:
    lib = exsce.compile(model, ("rne", "crba", "jacobian"), cache_dir=cache)
    assert not [p for p in (lib.path.parent / "src").iterdir() if p.name.endswith("_lanes.c")]
    rng = np.random.default_rng(seed)
    n = W + 1
    q = np.array([random_state(model, rng)[0] for _ in range(n)])
    v = rng.uniform(-1.0, 1.0, size=(2, n, lib.nv))
    assert_rows_are_single_states(lib, "rne", [q, v[0], v[1]], 2)
    assert_rows_are_single_states(lib, "crba", [q], 3)
    assert_rows_are_single_states(lib, "jacobian", [q], 2)


# -- the generated C ---------------------------------------------------------------------------------
def test_gcc_vectorizes_the_lane_loops(gen3_lib, tmp_path):
    """The lane loop of each lane file is vectorized by gcc at the default -O2 (the claim of
    exsce.codegen.lanes; with SSE2 alone, two lanes per instruction)."""
    src = gen3_lib.path.parent / "src"
    cc = shutil.which("gcc")
    if cc is None or "gcc" not in subprocess.run([cc, "--version"], capture_output=True, text=True).stdout.lower():
        pytest.skip("gcc is not installed")
    for solver in ("rne", "aba", "crba", "jacobian", "fpk"):
        path = src / f"{lane_name(gen3_lib.info(solver).function)}.c"
        text = path.read_text().splitlines()
        # the statements' loop is the body's last lane loop (the prelude's fill the sines before it)
        loop = max(k for k, line in enumerate(text, 1) if line.strip() == f"for (l = 0; l < {W}; ++l) {{")
        r = subprocess.run(
            [cc, "-std=c99", "-O2", "-c", str(path), "-o", str(tmp_path / "x.o"), "-fopt-info-vec-optimized"],
            capture_output=True,
            text=True,
        )
        assert r.returncode == 0, r.stderr
        vectorized = {int(m.group(1)) for m in re.finditer(r":(\d+):\d+: optimized: loop vectorized", r.stderr)}
        assert loop in vectorized, (solver, loop, r.stderr[-2000:])


def test_lane_files_compile_without_warnings(tmp_path):
    """The lane functions and the wrappers around them are C99 without warnings: a model with prismatic
    joints only (no sine), and a star whose unrolled CRBA clears M with memset (>= 400 zeros)."""
    flags = ["-O1", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wshadow", "-Wdouble-promotion"]
    prismatic = chain_model([{"type": "prismatic", "axis": (1, 0, 0)}, {"type": "prismatic", "axis": (0, 0.6, 0.8)}])
    star = chain_model([{"axis": (0, 0, 1), "parent": 0, "p": (0.1 * k, 0.0, 0.0)} for k in range(24)])
    for model in (prismatic, star):
        lib = exsce.compile(model, ("rne", "crba", "fpk"), cache_dir=tmp_path, cflags=flags)
        src = lib.path.parent / "src"
        assert (src / f"{lane_name(lib.info('crba').function)}.c").is_file()
        rng = np.random.default_rng(1)
        for solver in lib.solvers:
            assert_rows_are_single_states(lib, solver, random_inputs(lib, solver, 2 * W + 1, rng), 1)
    assert "memset(M, 0, sizeof(double[24][24][8]));" in (src / f"{lane_name(lib.info('crba').function)}.c").read_text()
