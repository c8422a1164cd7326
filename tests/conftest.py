"""Shared test helpers: paths to the reference data and model comparison."""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest

from exsce.model.index import RobotModel

REPO = Path(__file__).resolve().parents[1]
SHIPPED_REFERENCE = REPO / "tests" / "data" / "reference"
#: set to 1, the suite behaves as in a plain clone: the research material beside the repository is
#: reported absent (``.ci/run`` runs the tests that read it once that way)
NO_RESEARCH_ENV = "EXSCE_TESTS_WITHOUT_RESEARCH"
#: a file name: every test that reads the research material appends its ``file::function`` there
#: (``.ci/run`` runs those tests again in a plain clone, where they must skip, not fail)
RESEARCH_LOG_ENV = "EXSCE_TESTS_RESEARCH_LOG"


def _research_root() -> Path | None:
    """``../shared/reference`` when it is beside the repository (and not switched off), else None.

    The only place of the suite that knows where the research material lives: every test reads it
    through :func:`reference` or :func:`reference_glob` (tests/test_suite_hygiene.py checks this)."""
    if os.environ.get(NO_RESEARCH_ENV, "") not in ("", "0"):
        return None
    root = REPO.parent / "shared" / "reference"
    return root if root.is_dir() else None


RESEARCH = _research_root()

#: environment variables of the developer's shell that the robif, the HIL tools or the CLI read:
#: removed for the whole session, so that they cannot change a test's outcome
SCRUBBED_PREFIXES = ("EXSCE_GEN3_", "EXSCE_HIL_", "EXSCE_BINDINGS_", "ROS_PACKAGE_PATH")


@pytest.fixture(autouse=True, scope="session")
def _no_developer_environment() -> Iterator[None]:
    """Remove EXSCE_GEN3_* / EXSCE_HIL_* / EXSCE_BINDINGS_* / ROS_PACKAGE_PATH for the session (children
    inherit the clean environment); tests that need one set it on their own subprocess's environment."""
    with pytest.MonkeyPatch.context() as mp:
        for key in [k for k in os.environ if k.startswith(SCRUBBED_PREFIXES)]:
            mp.delenv(key)
        yield


@pytest.fixture(autouse=True, scope="session")
def _session_bindings_cache(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """The bindings' library cache (exsce.compile, the mock Gen3's dynamics) in a folder of this
    session, not the developer's ~/.cache: every library is compiled once per test run, and a
    stale or foreign cached library cannot change a test's outcome."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("XDG_CACHE_HOME", str(tmp_path_factory.mktemp("xdg-cache")))
        yield


@pytest.fixture(autouse=True, scope="session")
def _session_temp_folder(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Every temporary file of the session and of its children (``exsce-hil up``'s credentials
    folders, Ray's session folders, compilers' scratch files) in one short folder of this session,
    removed at its end: the suite leaves nothing in /tmp, even where a test kills a process that
    would have cleaned up (pytest's own tmp_path folders stay where pytest keeps them)."""
    tmp_path_factory.getbasetemp()  # fixed before TMPDIR changes
    folder = tempfile.mkdtemp(prefix="exsce-tests-")  # short: Ray's socket paths must stay < 108 bytes
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("TMPDIR", folder)
        mp.setattr(tempfile, "tempdir", folder)
        try:
            yield
        finally:
            shutil.rmtree(folder, ignore_errors=True)


@pytest.fixture(autouse=True, scope="session")
def _parallel_cmake_builds() -> Iterator[None]:
    """``cmake --build`` without ``-j`` (the README's documented commands that tests run verbatim)
    compiles one file per core in the tests: the same build, in less time on a multi-core machine.
    Under pytest-xdist the cores are shared by the workers (one each on 2 cores), so that a build
    does not take the core of a real-time HIL test running on the other worker."""
    workers = int(os.environ.get("PYTEST_XDIST_WORKER_COUNT", "1") or 1)
    with pytest.MonkeyPatch.context() as mp:
        mp.setenv("CMAKE_BUILD_PARALLEL_LEVEL", str(max(1, (os.cpu_count() or 1) // max(1, workers))))
        yield


def pytest_collection_modifyitems(items: list[pytest.Item]) -> None:
    """The units pytest-xdist hands out (``--dist loadgroup``, pyproject's addopts): a test file, whole,
    so that its module-scoped fixtures (a sweep, a build, a world) are built once; the files marked
    ``xdist_group("hil-real-time")`` (the HIL chain on the wall clock: mock, bridge and ``main`` at
    1 kHz) together, one after another on one worker, never two of them at once."""
    for item in items:
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.nodeid.split("::", 1)[0]))


@pytest.fixture
def umask_027() -> Iterator[None]:
    """The umask 027 for one test (files 0640, folders 0750), the caller's restored after it."""
    old = os.umask(0o027)
    try:
        yield
    finally:
        os.umask(old)


def example_robot_data_robots() -> Path:
    """The ``robots`` folder of example-robot-data, located through the package itself: its Python
    module when it has one, else its installed distribution's file list; skips (naming the reason)
    when it is not installed."""
    try:
        import example_robot_data  # type: ignore[import-not-found]

        return Path(example_robot_data.getModelPath("ur_description/urdf/ur5_robot.urdf")) / "robots"
    except (ImportError, AttributeError, OSError, ValueError):
        pass
    from importlib.metadata import PackageNotFoundError, distribution

    try:
        dist = distribution("example-robot-data")
    except PackageNotFoundError:
        pytest.skip("example-robot-data is not installed (pip install example-robot-data)")
    for f in dist.files or ():
        parts = f.parts
        if "robots" in parts and parts[parts.index("robots") - 1] == "example-robot-data":
            return Path(str(dist.locate_file(Path(*parts[: parts.index("robots") + 1]))))
    pytest.skip("example-robot-data is installed without its robots folder")


def example_robot(path: str) -> Path:
    """The URDF ``path`` of example-robot-data's robots folder; skips (naming it) when it is absent."""
    full = example_robot_data_robots() / path
    if not full.exists():
        pytest.skip(f"example-robot-data does not provide {path}")
    return full


def reference(*parts: str) -> Path:
    """A path of the reference data: the copy in tests/data/reference (see its PROVENANCE.md) when it
    holds it, else ../shared/reference; skips the test when neither has it.

    The skip reason names the path relative to the repository (as the README does), never
    this machine's absolute path.
    """
    if parts:
        shipped = SHIPPED_REFERENCE.joinpath(*parts)
        if shipped.exists():
            return shipped
    path = RESEARCH.joinpath(*parts) if RESEARCH else None
    if path is None or not path.exists():
        shown = "/".join(("../shared/reference", *parts))
        pytest.skip(f"reference data not available: {shown} (the research material beside the repository)")
    _log_research_reader()
    return path


def _log_research_reader() -> None:
    """Append the running test (``file::function``, without parameters) to $EXSCE_TESTS_RESEARCH_LOG."""
    log, current = os.environ.get(RESEARCH_LOG_ENV), os.environ.get("PYTEST_CURRENT_TEST")
    if log and current:
        node = current.rsplit(" (", 1)[0].split("[", 1)[0]
        with open(log, "a", encoding="utf-8") as f:
            f.write(node + "\n")


def reference_glob(folder: str, *patterns: str) -> list[Path]:
    """The files of the research material's ``folder`` matching any of ``patterns`` (sorted); empty
    when the material is absent, so that module-level parametrizations collect without it (a test
    that needs it calls :func:`reference` to skip)."""
    if RESEARCH is None:
        return []
    root = RESEARCH / folder
    return sorted({p for pattern in patterns for p in root.glob(pattern)})


def research_params(paths: list[Path]) -> list:
    """``paths`` as parameters, or one parameter ``None`` (id ``research-material-absent``) when there
    are none: the test then skips through :func:`reference` with its reason, instead of pytest's
    anonymous "empty parameter set"."""
    return list(paths) or [pytest.param(None, id="research-material-absent")]


def assert_models_close(a: RobotModel, b: RobotModel, atol: float = 1e-12, names: bool = True) -> None:
    """Same tree, same types and axes; numbers equal within ``atol``."""
    assert a.dof == b.dof
    assert len(a.joints) == len(b.joints)
    assert len(a.bodies) == len(b.bodies)
    if names:
        assert [j.name for j in a.joints] == [j.name for j in b.joints]
        assert [x.name for x in a.bodies] == [x.name for x in b.bodies]
        assert a.root == b.root
    for ja, jb in zip(a.joints, b.joints, strict=True):
        assert ja.type == jb.type, ja.name
        if names:
            assert (ja.parent, ja.child) == (jb.parent, jb.child)
        np.testing.assert_allclose(ja.placement.matrix(), jb.placement.matrix(), atol=atol, rtol=0, err_msg=ja.name)
        if ja.dof:
            np.testing.assert_allclose(ja.axis, jb.axis, atol=atol, rtol=0, err_msg=ja.name)
        assert ja.limits == jb.limits, ja.name
    for ba, bb in zip(a.bodies, b.bodies, strict=True):
        assert (ba.inertia is None) == (bb.inertia is None), ba.name
        if ba.inertia and bb.inertia:
            assert ba.inertia.mass == pytest.approx(bb.inertia.mass, abs=atol)
            np.testing.assert_allclose(ba.inertia.com, bb.inertia.com, atol=atol, rtol=0)
            np.testing.assert_allclose(ba.inertia.rotational, bb.inertia.rotational, atol=atol, rtol=0)


@pytest.fixture(scope="module")
def gen3_bin(tmp_path_factory) -> dict[str, Path]:
    """targets/kinova_gen3 and the generated gen3 project, built once per session (hil_support)."""
    from hil_support import gen3_build

    return gen3_build(tmp_path_factory)


@pytest.fixture(scope="module")
def gen3_pd(tmp_path_factory) -> dict[str, Path]:
    """The generated gen3 project with the pd controller (--law controller), built once per session (hil_support)."""
    from hil_support import gen3_pd_build

    return gen3_pd_build(tmp_path_factory)


@pytest.fixture(scope="module")
def gen3_asan(tmp_path_factory) -> dict[str, Path]:
    """targets/kinova_gen3 built with ASan and UBSan, once per session (hil_support)."""
    from hil_support import gen3_sanitized_build

    return gen3_sanitized_build(tmp_path_factory)


@pytest.fixture
def procs(tmp_path):
    """The HIL processes a test starts (hil_support.Procs), all stopped at its end."""
    from hil_support import Procs

    p = Procs(tmp_path)
    try:
        yield p
    finally:
        p.stop_all()
