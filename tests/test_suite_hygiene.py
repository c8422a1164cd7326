"""The suite itself: the developer's shell cannot change outcomes, and nothing is dropped silently."""

from __future__ import annotations

import ast
import os
import re
import subprocess
import sys

import pytest

from codegen_support import compilers
from conftest import REPO, RESEARCH, SCRUBBED_PREFIXES, SHIPPED_REFERENCE


def test_developer_environment_is_scrubbed():
    assert [k for k in os.environ if k.startswith(SCRUBBED_PREFIXES)] == []


def test_a_developer_shell_with_gen3_and_hil_variables_changes_nothing():
    """The check above, run by pytest in a shell that sets variables the robif and the HIL read
    (so it passes because of the fixture, not because this shell happens to be clean)."""
    env = {
        **os.environ,
        "EXSCE_GEN3_WATCHDOG_MS": "1",
        "EXSCE_GEN3_DEVICE": "/dev/developer-tty",
        "EXSCE_HIL_ROBOT_ID": "somebody-else",
    }
    node = "tests/test_suite_hygiene.py::test_developer_environment_is_scrubbed"
    r = subprocess.run(
        [sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider", node],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert r.returncode == 0 and "1 passed" in r.stdout, r.stdout + r.stderr


def test_both_compilers_are_parameters_even_when_one_is_missing(monkeypatch):
    """A missing compiler shows up as a skip with its reason, not as a vanished parametrization."""
    import shutil

    real = shutil.which
    monkeypatch.setattr(shutil, "which", lambda name, *a, **k: None if name == "clang" else real(name, *a, **k))
    params = compilers()
    assert [p.values[0] for p in params] == ["gcc", "clang"]
    clang = params[1].marks[0]
    assert clang.name == "skipif" and clang.args[0] is True and clang.kwargs["reason"] == "clang not installed"


def test_example_robot_data_is_found_through_the_package():
    pytest.importorskip("pinocchio")
    from conftest import example_robot_data_robots

    robots = example_robot_data_robots()
    assert (robots / "ur_description" / "urdf" / "ur5_robot.urdf").is_file()


def test_shipped_reference_data_is_a_verbatim_copy():
    """tests/data/reference holds copies, byte for byte, of ../shared/reference (when present),
    and every file there is listed in its PROVENANCE.md."""
    files = sorted(p for p in SHIPPED_REFERENCE.rglob("*") if p.is_file() and p.name != "PROVENANCE.md")
    assert len(files) >= 15
    provenance = (SHIPPED_REFERENCE / "PROVENANCE.md").read_text()
    for f in files:
        rel = f.relative_to(SHIPPED_REFERENCE)
        assert rel.parts[0] in provenance and (f.name in provenance or f.suffix == ".json" or f.name == "LICENSE")
    if RESEARCH is None:
        pytest.skip("../shared/reference is not beside the repository: nothing to compare the copy with")
    for f in files:
        original = RESEARCH / f.relative_to(SHIPPED_REFERENCE)
        assert original.read_bytes() == f.read_bytes(), f


def _research_literals(source: str) -> list[tuple[int, str]]:
    """(line, text) of the string literals of ``source`` that name the research folder (``shared`` as
    a path part), except docstrings and the expected texts of assertions."""
    tree = ast.parse(source)
    skip: set[int] = set()
    for node in ast.walk(tree):
        body = getattr(node, "body", None)
        if isinstance(body, list) and body and isinstance(body[0], ast.Expr):
            skip.add(id(body[0].value))
        if isinstance(node, ast.Assert):
            skip.update(id(n) for n in ast.walk(node))
    return sorted(
        (node.lineno, node.value)
        for node in ast.walk(tree)
        if isinstance(node, ast.Constant)
        and isinstance(node.value, str)
        and id(node) not in skip
        and re.search(r"(^|[/\\])shared([/\\]|$)", node.value)
    )


def test_only_conftest_knows_where_the_research_material_is():
    """A test reads ../shared only through conftest's skipping helpers (reference, reference_glob),
    so that it skips with its reason in a plain clone instead of failing."""
    offenders = []
    for path in sorted((REPO / "tests").rglob("*.py")):
        if path.parent == REPO / "tests" and path.name in ("conftest.py", "test_suite_hygiene.py"):
            continue  # the helper itself, and this check (its own reads go through conftest.RESEARCH)
        offenders += [
            f"{path.relative_to(REPO)}:{line}: {text!r}" for line, text in _research_literals(path.read_text())
        ]
    assert offenders == []


def test_the_research_literal_check_finds_a_direct_read():
    """The check above flags the forms a direct read takes, and not docstrings or expected messages."""
    folder = "sha" + "red"  # assembled, so that this file itself holds no read of the folder
    direct = f'ROOT = X.parent / "{folder}" / "reference"\np = Path("../{folder}/reference/bdd")\n'
    assert [line for line, _ in _research_literals(direct)] == [1, 2]
    allowed = f'def f():\n    """Reads ../{folder}/reference."""\n    assert "../{folder}/reference/x" in msg\n'
    assert _research_literals(allowed) == []
