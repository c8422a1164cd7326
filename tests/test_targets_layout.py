"""Every target has one home: ``targets/<name>/`` holds its README and its C or templates."""

from __future__ import annotations

import argparse
import fnmatch
import subprocess
import sys
import tomllib
from pathlib import Path

from exsce.cli import build_parser
from exsce.targets import target_files, target_names

REPO = Path(__file__).resolve().parents[1]
TARGETS_DIR = REPO / "targets"
TEMPLATES_DIR = REPO / "gen" / "exsce" / "codegen" / "templates"


def test_every_target_folder_has_a_readme_and_its_c_or_templates():
    folders = sorted(p.name for p in TARGETS_DIR.iterdir() if p.is_dir() and p.name != "__pycache__")
    assert folders == target_names() == ["kinova_gen3", "mujoco", "print", "sim"]
    for name in folders:
        folder = TARGETS_DIR / name
        assert (folder / "README.md").is_file(), name
        assert list(folder.glob("*.c")) or list(folder.glob("*.c.j2")), f"{name}: no C sources or C templates"
    assert (TARGETS_DIR / "print" / "main.c.j2").is_file()
    assert {p.name for p in (TARGETS_DIR / "sim").glob("*.j2")} == {"main.c.j2", "robif_sim.c.j2", "robif_sim.h.j2"}


def test_the_shared_templates_hold_no_target():
    """gen/exsce/codegen/templates has only the solver/library templates, no per-target folder."""
    assert not [p for p in TEMPLATES_DIR.iterdir() if p.is_dir() and p.name != "__pycache__"]
    assert sorted(p.name for p in TEMPLATES_DIR.glob("*.j2")) == [
        "CMakeLists.txt.j2",
        "gripper.c.j2",  # the gripper stage of the sim and mujoco loops
        "gripper.h.j2",
        "joint_limits.c.j2",  # the joint-limit stage of the controllers (sim, mujoco, kinova_gen3)
        "joint_limits.h.j2",
        "pose_ramp.c.j2",  # the Cartesian set-point ramp of the sim/mujoco mains and the kinova_gen3 law
        "sincos.c.j2",
        "solver.c.j2",
        "solvers.h.j2",
        "trajectory.c.j2",  # the solvers library's trajectory module (every project with a controller)
        "trajectory.h.j2",
    ]


def test_the_cli_offers_exactly_the_target_folders():
    parser = build_parser()
    subparsers = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    target = next(a for a in subparsers.choices["generate"]._actions if a.dest == "target")
    assert sorted(target.choices) == target_names()


def test_package_data_ships_every_file_of_the_target_folders():
    """A non-editable install must carry each target's files (pyproject package-data globs)."""
    config = tomllib.loads((REPO / "pyproject.toml").read_text())
    globs = config["tool"]["setuptools"]["package-data"]["exsce.targets"]
    for path in TARGETS_DIR.rglob("*"):
        if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".py", ".pyc"):
            rel = path.relative_to(TARGETS_DIR).as_posix()
            assert any(fnmatch.fnmatch(rel, g) and rel.count("/") == g.count("/") for g in globs), rel
    codegen = config["tool"]["setuptools"]["package-data"]["exsce.codegen"]
    for path in TEMPLATES_DIR.glob("*.j2"):
        assert any(fnmatch.fnmatch(f"templates/{path.name}", g) for g in codegen), path.name


def test_target_files_copy_no_templates():
    files = target_files("kinova_gen3")
    assert "exsce_gen3.c" in files and "README.md" in files
    assert not [rel for rel in files if rel.endswith(".j2") or "__pycache__" in rel]
    assert target_files("sim") == {"README.md": (TARGETS_DIR / "sim" / "README.md").read_text()}


def test_import_exsce_is_not_shadowed_by_a_folder_named_exsce(tmp_path):
    """From the folder that holds a clone named ``exsce`` (a folder without ``__init__.py``), ``import
    exsce`` is still the installed package, not an empty namespace package made of the clone."""
    (tmp_path / "exsce" / "gen").mkdir(parents=True)
    (tmp_path / "exsce" / "README.md").write_text("a clone\n")
    code = (
        "import exsce, exsce.targets; print(exsce.__file__); print(callable(exsce.compile)); "
        "print(exsce.targets.target_names())"
    )
    r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    file, compiles, targets = r.stdout.splitlines()
    assert Path(file).name == "__init__.py" and compiles == "True"
    assert targets == str(target_names())
