"""Python bindings (exsce.compile): batch calls against Pinocchio, shapes, the cache, the GIL, errors."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import exsce
from exsce.bindings import NATIVE_CFLAGS, PORTABLE_CFLAGS, BuildError, default_cache_dir
from exsce.bindings.build import default_cflags, find_compiler
from exsce.errors import ModelError, UsageError
from exsce.model import default_model_path, load_default_model
from exsce.model.dynamics_check import singular_joints
from exsce.synth import default_end_frame

from codegen_support import HAND_MODELS, assert_close, chain_model, pin_oracle
from strategies import robot_models

REPO = Path(__file__).resolve().parents[1]
SOLVERS = ("rne", "aba", "crba", "jacobian", "gravity", "fpk")


@pytest.fixture(scope="module")
def cache(tmp_path_factory) -> Path:
    return tmp_path_factory.mktemp("bindings-cache")


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


@pytest.fixture(scope="module")
def gen3_lib(gen3, cache):
    """Every built-in solver of the Gen3 (the default flags)."""
    return exsce.compile(gen3, cache_dir=cache)


def _forget_loaded() -> None:
    """Drop the in-process memo of loaded libraries, so that the next compile goes to the cache."""
    from exsce import bindings

    bindings._loaded.clear()


def _child_env(**extra: str) -> dict[str, str]:
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join([str(REPO / "gen"), str(REPO / "tests"), env.get("PYTHONPATH", "")])
    env.update(extra)
    return env


# -- against Pinocchio -------------------------------------------------------------------------
def check_batch_against_pinocchio(model, lib, rng, states: int) -> None:
    """One batch call per solver on ``states`` random states; every row equals Pinocchio's to 1e-9."""
    po = pin_oracle(model)
    n = model.dof
    frame = model.frame(default_end_frame(model))
    q, qd, qdd = rng.uniform(-2.0, 2.0, size=(3, states, n))
    tau = rng.uniform(-10.0, 10.0, size=(states, n))
    rne, aba, crba, jac = lib.rne(q, qd, qdd), lib.aba(q, qd, tau), lib.crba(q), lib.jacobian(q)
    grav = lib.gravity(q)
    bodies, end = lib.fpk(q)
    assert rne.shape == aba.shape == grav.shape == (states, n)
    assert crba.shape == (states, n, n) and jac.shape == (states, 6, n)
    assert bodies.shape == (states, len(model.bodies) - 1, 4, 4) and end.shape == (states, 4, 4)
    for k in range(states):
        assert_close(rne[k], po.rne(q[k], qd[k], qdd[k]), what=f"rne, state {k}")
        assert_close(aba[k], po.aba(q[k], qd[k], tau[k]), what=f"aba, state {k}")
        assert_close(crba[k], po.crba(q[k]), what=f"crba, state {k}")
        assert_close(jac[k], po.frame_jacobian(q[k], frame.body, frame.placement), what=f"jacobian, state {k}")
        assert_close(grav[k], po.rne(q[k], np.zeros(n), np.zeros(n)), what=f"gravity, state {k}")
        assert_close(end[k], po.frame_pose(q[k], frame.body, frame.placement), what=f"fpk end frame, state {k}")
        for got, ref in zip(bodies[k], po.body_poses(q[k]), strict=True):
            assert_close(got, ref, what=f"fpk bodies, state {k}")


@settings(max_examples=4, deadline=None, suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large])
@given(model=robot_models(min_joints=1, max_joints=10, offsets=True), seed=st.integers(0, 2**32 - 1))
def test_random_trees_batch_calls_match_pinocchio(model, seed, cache):
    pytest.importorskip("pinocchio")
    assume(model.dof > 0 and not singular_joints(model))
    lib = exsce.compile(model, SOLVERS, cache_dir=cache)
    check_batch_against_pinocchio(model, lib, np.random.default_rng(seed), states=64)


@pytest.mark.parametrize("name", ["branched", "offsets-and-fixed"])
def test_hand_trees_batch_calls_match_pinocchio(name, cache):
    """Branches, fixed joints, prismatic joints and joint offsets (the hand-made trees)."""
    pytest.importorskip("pinocchio")
    model = chain_model(HAND_MODELS[name])
    check_batch_against_pinocchio(model, exsce.compile(model, SOLVERS, cache_dir=cache), np.random.default_rng(4), 32)


def test_gen3_batch_calls_match_pinocchio(gen3, gen3_lib):
    pytest.importorskip("pinocchio")
    check_batch_against_pinocchio(gen3, gen3_lib, np.random.default_rng(7), states=64)


# -- one state and a batch -------------------------------------------------------------------
def test_single_states_equal_batch_rows(gen3_lib):
    lib, n = gen3_lib, gen3_lib.dof
    rng = np.random.default_rng(11)
    q, qd, qdd = rng.uniform(-2, 2, size=(3, 9, n))
    f_ext = rng.normal(size=(9, len(lib.bodies), 6))
    batch = {
        "rne": lib.rne(q, qd, qdd),
        "rne_fext": lib.rne_fext(q, qd, qdd, f_ext),
        "aba": lib.aba(q, qd, qdd),
        "crba": lib.crba(q),
        "jacobian": lib.jacobian(q),
        "gravity": lib.gravity(q),
        "fvk": lib.fvk(q, qd),
        "fak": lib.fak(q, qd, qdd),
        "fpk": lib.fpk(q)[1],
    }
    for k in range(9):
        one = {
            "rne": lib.rne(q[k], qd[k], qdd[k]),
            "rne_fext": lib.rne_fext(q[k], qd[k], qdd[k], f_ext[k]),
            "aba": lib.aba(q[k], qd[k], qdd[k]),
            "crba": lib.crba(q[k]),
            "jacobian": lib.jacobian(q[k]),
            "gravity": lib.gravity(q[k]),
            "fvk": lib.fvk(q[k], qd[k]),
            "fak": lib.fak(q[k], qd[k], qdd[k]),
            "fpk": lib.fpk(q[k])[1],
        }
        for solver, value in one.items():
            assert value.shape == batch[solver].shape[1:], solver
            assert np.array_equal(value, batch[solver][k]), solver
    # a single state given with a batch is used for every state of the batch
    zero = np.zeros(n)
    held = lib.rne(q, zero, zero)
    assert held.shape == (9, n) and all(np.array_equal(held[k], lib.rne(q[k], zero, zero)) for k in range(9))
    assert np.array_equal(lib.rne(q[0], qd, qdd)[5], lib.rne(q[0], qd[5], qdd[5]))
    # lists, integers and non-contiguous views are converted
    assert np.array_equal(lib.crba([0] * n), lib.crba(np.zeros(n)))
    wide = np.zeros((9, 2 * n))
    wide[:, ::2] = q
    assert np.array_equal(lib.crba(wide[:, ::2]), batch["crba"])
    assert lib.rne(np.zeros((0, n)), np.zeros((0, n)), np.zeros((0, n))).shape == (0, n)


def test_bad_arguments_are_clear_errors(gen3_lib):
    lib = gen3_lib
    z = np.zeros(7)
    with pytest.raises(ValueError, match=r"rne: qd must have shape \(7,\) \(one state\) or \(N, 7\) \(N states\), got"):
        lib.rne(z, np.zeros(6), z)
    with pytest.raises(ValueError, match=r"crba: q must have shape .* got \(2, 3, 7\)"):
        lib.crba(np.zeros((2, 3, 7)))
    with pytest.raises(ValueError, match="aba: tau has 4 states, the arguments before it 3"):
        lib.aba(np.zeros((3, 7)), z, np.zeros((4, 7)))
    with pytest.raises(ValueError, match=r"rne_fext: f_ext must have shape \(8, 6\)"):
        lib.rne_fext(z, z, z, np.zeros(6))
    with pytest.raises(ValueError, match="jacobian: q must be an array of numbers"):
        lib.jacobian(["a"] * 7)
    with pytest.raises(TypeError, match=r"rne takes 3 arrays \(q, qd, qdd\), got 2"):
        lib.call("rne", z, z)


def test_a_solver_left_out_is_named(gen3, cache):
    lib = exsce.compile(gen3, ["rne"], cache_dir=cache)
    assert lib.solvers == ("rne",)
    with pytest.raises(AttributeError, match=r"the solver 'crba' is not in this library \(it has rne\)"):
        lib.crba(np.zeros(7))


def test_bad_compile_requests(gen3, cache):
    with pytest.raises(UsageError, match="unknown solver 'rnea'"):
        exsce.compile(gen3, ["rnea"], cache_dir=cache)
    with pytest.raises(UsageError, match="no movable joint"):
        exsce.compile(chain_model([{"type": "fixed"}]), cache_dir=cache)
    massless = chain_model([{"axis": (0, 0, 1), "mass": 0.0}])
    with pytest.raises(ModelError, match="the solver aba was requested"):
        exsce.compile(massless, ["aba"], cache_dir=cache)
    assert "aba" not in exsce.compile(massless, cache_dir=cache).solvers  # left out of the default set
    with pytest.raises(TypeError, match="model must be"):
        exsce.compile(42)


# -- the cache ---------------------------------------------------------------------------------
def test_cache_hit_does_not_recompile(gen3, tmp_path):
    model = chain_model(HAND_MODELS["rrp"])
    first = exsce.compile(model, ["rne", "crba"], cache_dir=tmp_path)
    assert first.compiled and first.path.is_file() and first.path.parent.parent == tmp_path
    mtime = first.path.stat().st_mtime_ns
    _forget_loaded()
    again = exsce.compile(model, ["rne", "crba"], cache_dir=tmp_path)
    assert not again.compiled
    assert again.path == first.path and again.key == first.key
    assert again.path.stat().st_mtime_ns == mtime
    assert [p.name for p in tmp_path.iterdir()] == [first.path.parent.name]  # no temporary folder left
    meta = json.loads((first.path.parent / "build.json").read_text())
    assert meta["key"] == first.key and set(default_cflags(find_compiler())) <= set(meta["flags"])
    # other solvers, gravity or flags are other libraries
    keys = {
        first.key,
        exsce.compile(model, ["rne"], cache_dir=tmp_path).key,
        exsce.compile(model, ["rne", "crba"], gravity=(0, 0, -9.8), cache_dir=tmp_path).key,
        exsce.compile(model, ["rne", "crba"], cflags=["-O1"], cache_dir=tmp_path).key,
    }
    assert len(keys) == 4


def test_the_default_build_is_native_and_gives_the_portable_bits(gen3, tmp_path, monkeypatch):
    """The default flags build for this machine where the compiler takes -march=native (gcc and clang on
    x86-64 and aarch64); EXSCE_BINDINGS_NATIVE=0 (and cflags=PORTABLE_CFLAGS) gives the portable -O2 build,
    another library with the same results bit for bit, batches and single states (no FMA contraction where
    the CPU has FMA)."""
    cc = find_compiler()
    probe = subprocess.run([cc.path, "-march=native", "-###", "-E", "-x", "c", "-"], input="", capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"{cc.command} does not take -march=native here")
    native = exsce.compile(gen3, SOLVERS, cache_dir=tmp_path)
    flags = json.loads((native.path.parent / "build.json").read_text())["flags"]
    assert flags[-len(NATIVE_CFLAGS) :] == list(NATIVE_CFLAGS)
    monkeypatch.setenv("EXSCE_BINDINGS_NATIVE", "0")
    portable = exsce.compile(gen3, SOLVERS, cache_dir=tmp_path)
    assert json.loads((portable.path.parent / "build.json").read_text())["flags"][-1:] == list(PORTABLE_CFLAGS)
    assert portable.key != native.key
    assert exsce.compile(gen3, SOLVERS, cache_dir=tmp_path, cflags=PORTABLE_CFLAGS).key == portable.key
    monkeypatch.setenv("EXSCE_BINDINGS_NATIVE", "1")
    assert exsce.compile(gen3, SOLVERS, cache_dir=tmp_path).key == native.key
    rng = np.random.default_rng(7)
    n = gen3.dof
    q = rng.uniform(-np.pi, np.pi, size=(203, n))
    qd, qdd = rng.uniform(-2.0, 2.0, size=(2, 203, n))
    args = {"rne": (q, qd, qdd), "aba": (q, qd, qdd), "crba": (q,), "jacobian": (q,), "gravity": (q,), "fpk": (q,)}
    for solver, x in args.items():
        for a, b in zip(native.call(solver, *x), portable.call(solver, *x), strict=True):
            assert np.array_equal(a, b), solver
        for a, b in zip(
            native.call(solver, *(v[5] for v in x)), portable.call(solver, *(v[5] for v in x)), strict=True
        ):
            assert np.array_equal(a, b), solver


def test_default_native_flags_the_compiler_refuses_build_portable(tmp_path, monkeypatch):
    """Default flags that the compiler refuses even on an empty file: the portable build, not an error; the
    same flags given as cflags=...: the build's error."""
    from exsce import bindings

    refused = ("-O2", "-fno-such-flag-exsce")
    monkeypatch.setattr(bindings, "NATIVE_CFLAGS", refused)
    monkeypatch.setattr(bindings, "default_cflags", lambda cc: refused)
    model = chain_model(HAND_MODELS["rrp"])
    lib = exsce.compile(model, ["rne"], cache_dir=tmp_path)
    assert json.loads((lib.path.parent / "build.json").read_text())["flags"][-1:] == list(PORTABLE_CFLAGS)
    _forget_loaded()
    with pytest.raises(BuildError, match="failed"):
        exsce.compile(model, ["rne"], cache_dir=tmp_path, cflags=refused)


def test_an_incomplete_cache_entry_is_rebuilt(tmp_path):
    """A cache folder whose library was deleted (by hand, a crash) is replaced, not an error forever."""
    model = chain_model(HAND_MODELS["rrp"])
    first = exsce.compile(model, ["rne"], cache_dir=tmp_path)
    first.path.unlink()
    _forget_loaded()
    again = exsce.compile(model, ["rne"], cache_dir=tmp_path)
    assert again.compiled and again.path == first.path and again.path.is_file()
    q = np.array([0.1, 0.2, 0.3])
    assert np.isfinite(again.rne(q, q, q)).all()


def test_single_state_outputs_are_their_own_arrays(gen3, cache):
    lib = exsce.compile(gen3, ["fpk", "rne"], cache_dir=cache)
    q = np.linspace(-0.5, 0.5, 7)
    tau = lib.rne(q, q, q)
    assert tau.base is None and tau.flags.owndata
    np.testing.assert_array_equal(tau, lib.rne(q[None], q[None], q[None])[0])  # the values, not a copy of zeros
    assert np.abs(tau).max() > 0.1
    body, frame = lib.fpk(q)
    assert frame.base is None and not np.shares_memory(body, frame)


def test_the_cache_default_location(monkeypatch, tmp_path):
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert default_cache_dir() == tmp_path / "xdg" / "exsce" / "bindings"
    monkeypatch.delenv("XDG_CACHE_HOME")
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    assert default_cache_dir() == tmp_path / "home" / ".cache" / "exsce" / "bindings"


_CHILD = """
import json, sys
import numpy as np
import exsce
from codegen_support import HAND_MODELS, chain_model
lib = exsce.compile(chain_model(HAND_MODELS["branched"]), ["rne", "crba"], cache_dir=sys.argv[1])
q = np.linspace(-1, 1, 4 * lib.dof).reshape(4, lib.dof)
print(json.dumps({"key": lib.key, "compiled": lib.compiled, "path": str(lib.path), "m": lib.crba(q).tolist()}))
"""


def test_processes_with_an_empty_cache_and_at_once(cache, tmp_path):
    """Two processes compile the same model into one empty cache at the same time: both get a
    working library, one folder is left, and its key is this process's (the same sources)."""
    shared = tmp_path / "shared-cache"
    procs = [
        subprocess.Popen(
            [sys.executable, "-c", _CHILD, str(shared)], stdout=subprocess.PIPE, text=True, env=_child_env()
        )
        for _ in range(2)
    ]
    outs = []
    for p in procs:
        out, _ = p.communicate(timeout=180)
        assert p.returncode == 0
        outs.append(json.loads(out))
    here = exsce.compile(chain_model(HAND_MODELS["branched"]), ["rne", "crba"], cache_dir=cache)
    q = np.linspace(-1, 1, 4 * here.dof).reshape(4, here.dof)
    for o in outs:
        assert o["key"] == here.key
        assert o["path"] == str(shared / here.path.parent.name / here.path.name)
        assert np.array_equal(np.array(o["m"]), here.crba(q))
    assert [p.name for p in shared.iterdir()] == [here.path.parent.name]
    third = subprocess.run(
        [sys.executable, "-c", _CHILD, str(shared)], capture_output=True, text=True, env=_child_env(), timeout=180
    )
    assert third.returncode == 0, third.stderr
    assert json.loads(third.stdout)["compiled"] is False


def test_model_paths_give_the_same_library(gen3, cache, tmp_path):
    """A JSON-LD path, a URDF path and the RobotModel itself: the same sources, the same key."""
    from exsce.model.urdf_writer import model_to_urdf

    lib = exsce.compile(gen3, ["rne"], cache_dir=cache)
    assert exsce.compile(default_model_path(), ["rne"], cache_dir=cache).key == lib.key
    assert exsce.compile(None, ["rne"], cache_dir=cache).key == lib.key
    urdf = tmp_path / "arm.urdf"
    tree = chain_model(HAND_MODELS["rrp"])
    urdf.write_text(model_to_urdf(tree))
    from_urdf = exsce.compile(urdf, ["rne", "crba"], cache_dir=cache)
    direct = exsce.compile(tree, ["rne", "crba"], cache_dir=cache)
    q = np.array([0.3, -0.2, 0.1])
    np.testing.assert_allclose(from_urdf.crba(q), direct.crba(q), rtol=0, atol=1e-12)


def test_import_exsce_does_not_load_the_bindings():
    code = "import sys, exsce; print('numpy' in sys.modules, 'exsce.bindings' in sys.modules, callable(exsce.compile))"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=_child_env(), timeout=60)
    assert r.stdout.split() == ["False", "False", "True"], r.stderr


# -- the GIL -----------------------------------------------------------------------------------
def test_batch_calls_release_the_gil(gen3_lib):
    """While one thread runs long batch calls (at least 0.15 s in all), another Python thread keeps running:
    the longest pause between its loop iterations stays well below a call's duration (with the GIL held
    through a call, that pause would be the whole call)."""
    n = gen3_lib.dof
    q = np.random.default_rng(3).uniform(-2, 2, size=(450_000, n))  # ~50 ms a call native, ~150 ms at -O2
    window: dict[str, float] = {}
    started = threading.Event()

    def work() -> None:
        started.set()
        window["start"] = time.perf_counter()
        calls = 0
        while calls == 0 or time.perf_counter() - window["start"] < 0.15:
            gen3_lib.aba(q, q, q)
            calls += 1
        window["end"] = time.perf_counter()
        window["call"] = (window["end"] - window["start"]) / calls

    worker = threading.Thread(target=work)
    ticks = []
    worker.start()
    started.wait(10)
    while worker.is_alive():
        ticks.append(time.perf_counter())
    worker.join(60)
    during = np.array([t for t in ticks if window["start"] <= t <= window["end"]])
    duration = window["end"] - window["start"]
    pauses = np.diff(np.r_[window["start"], during, window["end"]])
    assert duration >= 0.15 and window["call"] > 0.02, "the batch calls are too short to tell"
    assert pauses.max() < 0.5 * window["call"], (pauses.max(), window["call"])


def test_threads_share_a_library(gen3_lib):
    """The solvers keep no state: batches run at once in several threads give the serial results."""
    from concurrent.futures import ThreadPoolExecutor

    rng = np.random.default_rng(5)
    batches = [rng.uniform(-2, 2, size=(3, 20_000, gen3_lib.dof)) for _ in range(4)]
    serial = [gen3_lib.aba(*b) for b in batches]
    with ThreadPoolExecutor(4) as pool:
        parallel = list(pool.map(lambda b: gen3_lib.aba(*b), batches))
    assert all(np.array_equal(a, b) for a, b in zip(serial, parallel, strict=True))


# -- compiler problems -------------------------------------------------------------------------
def test_missing_compiler_is_named(gen3, cache, monkeypatch, tmp_path):
    with pytest.raises(BuildError, match=r"needs the C compiler 'no-such-cc'.*none was found on PATH"):
        exsce.compile(gen3, ["rne"], cache_dir=cache, compiler="no-such-cc")
    monkeypatch.delenv("CC", raising=False)
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(BuildError, match=r"needs a C compiler \(cc, gcc, clang\).*install gcc or clang"):
        exsce.compile(gen3, ["rne"], cache_dir=cache)


def test_a_failed_build_is_a_build_error_and_leaves_nothing(gen3, tmp_path):
    with pytest.raises(BuildError, match=r"failed .* on the gen3 solvers"):
        exsce.compile(gen3, ["rne"], cache_dir=tmp_path, cflags=["-fno-such-flag-exsce"])
    assert list(tmp_path.iterdir()) == []


def test_generated_wrappers_compile_without_warnings(cache):
    """The batch wrappers are C99 like the solvers: -Wall -Wextra -Werror -pedantic."""
    model = chain_model(HAND_MODELS["offsets-and-fixed"])
    flags = ["-O0", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    lib = exsce.compile(model, cache_dir=cache, cflags=flags)
    assert set(lib.solvers) == {"fpk", "fvk", "fak", "rne", "rne_fext", "gravity", "aba", "crba", "jacobian"}
    assert lib.fvk(np.zeros(model.dof), np.ones(model.dof)).shape == (len(model.bodies) - 1, 6)


# -- the mock Gen3 runs on the bindings ----------------------------------------------------------
_MOCK = """
import json
from exsce.hil.mock import MockGen3
from exsce.model import load_default_model
mock = MockGen3(load_default_model())
print(json.dumps({"compiled": mock.dyn.lib.compiled, "path": str(mock.dyn.lib.path)}))
"""


def test_the_mock_compiles_once_per_model(tmp_path):
    """A mock process builds its ABA into the user cache once; the next one loads it."""
    env = _child_env(XDG_CACHE_HOME=str(tmp_path))
    runs = []
    for _ in range(2):
        r = subprocess.run([sys.executable, "-c", _MOCK], capture_output=True, text=True, env=env, timeout=180)
        assert r.returncode == 0, r.stderr
        runs.append(json.loads(r.stdout))
    assert [r["compiled"] for r in runs] == [True, False]
    assert runs[0]["path"] == runs[1]["path"]
    assert Path(runs[0]["path"]).is_relative_to(tmp_path / "exsce" / "bindings")


def test_the_mock_without_a_compiler_says_so(tmp_path):
    """exsce-hil mock on a machine without a C compiler: exit 2, one clear message, no traceback."""
    env = _child_env(XDG_CACHE_HOME=str(tmp_path), PATH=str(tmp_path))
    env.pop("CC", None)
    cmd = [sys.executable, "-m", "exsce.hil.cli", "mock", "--listen", "tcp/127.0.0.1:1"]
    r = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=120)
    assert r.returncode == 2, r.stderr
    assert "needs a C compiler (cc, gcc, clang)" in r.stderr and "Traceback" not in r.stderr
    assert not (tmp_path / "exsce").exists()


def test_cache_folders_that_cannot_be_used(gen3, tmp_path, monkeypatch):
    """An explicit cache folder that cannot be created is an error naming it; the default one
    falls back to a private folder of the temporary directory, never to someone else's."""
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    model = chain_model(HAND_MODELS["revolute-z"])
    with pytest.raises(BuildError, match=r"file/cache: cannot create the bindings cache folder"):
        exsce.compile(model, ["rne"], cache_dir=blocker / "cache")
    monkeypatch.setenv("XDG_CACHE_HOME", str(blocker / "xdg"))
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr("tempfile.tempdir", str(tmp))
    lib = exsce.compile(model, ["rne"])
    assert lib.path.parent.parent == tmp / f"exsce-bindings-{os.getuid()}"
    assert (lib.path.parent.parent.stat().st_mode & 0o777) == 0o700
    _forget_loaded()
    lib.path.parent.parent.chmod(0o777)  # now anyone could plant a library there
    with pytest.raises(BuildError, match="not used as the bindings cache"):
        exsce.compile(model, ["rne"])
