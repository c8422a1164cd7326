"""Nothing is written outside the output folder, by any command (issue 21, item 1).

Names from input files that become file names are checked; every writer keeps its files inside
its output root; ``-o`` through a dangling link is refused, missing parents are created, and
folders get the umask's mode — the same for every command that writes.
"""

from __future__ import annotations

import json
import os
import shutil
import stat
import subprocess
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest

from exsce.bdd.cli import main as bdd_main
from exsce.cli import main as gen_main
from exsce.env.cli import main as env_main

DATA = Path(__file__).resolve().parent / "data"
URDF = DATA / "broken" / "urdf_valid.urdf"
WORLD = DATA / "world" / "two.world.json"
BDD = DATA / "bdd" / "kitchen"
KITCHEN = Path(__file__).resolve().parents[1] / "examples" / "kitchen"
LOG = "t,q_j1,qd_j1,tau_j1\n0,0,0,0\n0.001,0.1,0.2,0.3\n"
VARIATION = 'import "two.floorplan"\n\na: {\n    wall_thickness : uniform([0.2, 0.25])\n}\n'

Main = Callable[[Sequence[str] | None], int]


def inputs(folder: Path) -> Path:
    """The input files of the commands, copied into ``folder`` (two.floorplan, a variation, a log, the world)."""
    folder.mkdir()
    shutil.copy(DATA / "world" / "two.floorplan", folder)
    shutil.copy(WORLD, folder)
    (folder / "two.variation").write_text(VARIATION, encoding="utf-8")
    (folder / "log.csv").write_text(LOG, encoding="utf-8")
    return folder


#: Every command that writes into an output folder: (main, arguments before -o OUT, the arguments after).
FOLDER_COMMANDS: dict[str, tuple[Main, list[str]]] = {
    "exsce-gen generate": (gen_main, ["--target", "print", "--urdf", str(URDF), "-q", "-o"]),
    "exsce-env build": (env_main, ["build", "{in}/two.floorplan", "--only", "mjcf", "-o"]),
    "exsce-env render": (env_main, ["render", "{in}/two.floorplan", "-o"]),
    "exsce-env vary": (env_main, ["vary", "{in}/two.floorplan", "{in}/two.variation", "-j", "1", "--build", "-o"]),
    "exsce-env world": (env_main, ["world", "{in}/two.world.json", "-o"]),
    "exsce-bdd gherkin": (bdd_main, ["gherkin", str(BDD), "-o"]),
}
#: Every command that writes one user-named file.
FILE_COMMANDS: dict[str, tuple[Main, list[str]]] = {
    "exsce-gen import-urdf": (gen_main, ["import-urdf", str(URDF), "-o"]),
    "exsce-gen inspect --dot": (gen_main, ["inspect", "--urdf", str(URDF), "--dot"]),
    "exsce-gen plot": (gen_main, ["plot", "{in}/log.csv", "-o"]),
    "exsce-bdd export": (bdd_main, ["export", str(BDD), "-o"]),
}
#: ``exsce-bdd run`` checks its report folder before any work (a real run builds targets: not here).
RUN = (bdd_main, ["run", str(KITCHEN / "kitchen.bdd"), "--target", "sim", "-o"])


def run(capsys: pytest.CaptureFixture[str], command: tuple[Main, list[str]], here: Path, out: Path) -> tuple[int, str]:
    main, args = command
    code = main([a.replace("{in}", str(here)) for a in args] + [str(out)])
    return code, capsys.readouterr().err


def tree(root: Path) -> dict[str, str]:
    """Every entry under ``root``: relative path -> kind (and a link's target)."""
    out = {}
    for p in sorted(root.rglob("*")):
        rel = p.relative_to(root).as_posix()
        out[rel] = f"-> {os.readlink(p)}" if p.is_symlink() else ("dir" if p.is_dir() else "file")
    return out


# -- names from the input -------------------------------------------------------------------------

HOSTILE = ["../x", "../../../x", "{abs}", "a/b", "..", ".", "a\x00b", "a\nb"]


@pytest.mark.parametrize("name", HOSTILE, ids=repr)
def test_a_world_name_that_is_no_file_name_is_exit_2_and_nothing_is_written(capsys, tmp_path, name):
    """The reproducer: ``"world": "../../../x"`` wrote x.xml three folders above ``out``; an absolute
    name wrote there and then failed with a traceback, leaving ``out/`` half written."""
    here = inputs(tmp_path / "in")
    name = name.replace("{abs}", str(tmp_path / "abs"))
    world = json.loads(WORLD.read_text(encoding="utf-8"))
    (here / "w.json").write_text(json.dumps({**world, "world": name}), encoding="utf-8")
    before = tree(tmp_path)
    code = env_main(["world", str(here / "w.json"), "-o", str(tmp_path / "a" / "b" / "c" / "out")])
    err = capsys.readouterr().err
    assert code == 2, err
    assert err == f"exsce-env: error: {here / 'w.json'}: world: {name!r} cannot be a file name: {why(name)}\n"
    assert tree(tmp_path) == before


def why(name: str) -> str:
    """What the check says about each of :data:`HOSTILE`."""
    if name.startswith("/"):
        return "it is an absolute path"
    if name in (".", ".."):
        return f"it is {name!r}"
    return "it contains a path separator" if "/" in name else "it contains a control character"


@pytest.mark.parametrize("name", ["../x", "a/b", "a\nb"], ids=repr)
def test_a_variant_world_name_that_is_no_file_name_is_refused(tmp_path, name):
    """``exsce-bdd run``'s floor-plan variants are named after the binding's world: the same check."""
    from exsce.bdd.run.jobs import floorplan_variants

    for f in ("kitchen.run.json", "kitchen.floorplan", "kitchen.variation"):
        shutil.copy(KITCHEN / f, tmp_path)
    world = json.loads((KITCHEN / "kitchen.world.json").read_text(encoding="utf-8"))
    (tmp_path / "kitchen.world.json").write_text(json.dumps({**world, "world": name}), encoding="utf-8")
    files, worlds, problems = floorplan_variants(tmp_path / "kitchen.run.json", tmp_path / "report")
    assert (files, worlds) == ({}, [])
    assert problems == [f"{tmp_path / 'kitchen.world.json'}: world: {name!r} cannot be a file name: {why(name)}"]


def test_a_sweep_list_naming_a_result_outside_its_folder_is_refused(capsys, tmp_path):
    """``exsce-bdd report`` reads ``jobs/<key>.json`` for each key of ``sweep.json``: a key is 16 hex digits."""
    report = tmp_path / "report"
    (report / "jobs").mkdir(parents=True)
    outside = {"status": "passed", "job": {"feature": "x.feature", "line": 1, "target": "sim"}, "steps": []}
    (tmp_path / "outside.json").write_text(json.dumps(outside), encoding="utf-8")
    (report / "sweep.json").write_text(json.dumps({"jobs": ["../../outside"]}), encoding="utf-8")
    assert bdd_main(["report", str(report)]) == 2
    assert f"{report / 'sweep.json'}: not a sweep list" in capsys.readouterr().err
    assert tree(report) == {"jobs": "dir", "sweep.json": "file"}


def test_a_damaged_cache_index_names_no_folder_outside_the_cache(tmp_path):
    from exsce.bdd.run.cache import BUILD_MARKER
    from exsce.bdd.run.drivers.project import _indexed

    elsewhere = tmp_path / "elsewhere"
    (elsewhere / "build").mkdir(parents=True)
    (elsewhere / BUILD_MARKER).write_text("x\n")
    (elsewhere / "build" / "main").write_text("#!/bin/sh\n")
    (tmp_path / "cache" / "sim" / "inputs").mkdir(parents=True)
    (tmp_path / "cache" / "sim" / "inputs" / "k").write_text("../../elsewhere\n")
    assert _indexed(tmp_path / "cache", "sim", "k") is None


# -- every writer stays inside its root (defence in depth) ---------------------------------------


@pytest.mark.parametrize("rel", ["../x", "/abs/x", "a/../../x", "", ".", "a//b", "a/./b", "a\x00b", "a\nb"], ids=repr)
def test_the_tree_writer_refuses_a_path_out_of_its_root(tmp_path, rel):
    from exsce.errors import UsageError
    from exsce.output import write_tree

    with pytest.raises(UsageError, match="cannot be a file name"):
        write_tree(tmp_path / "new" / "out", {"ok.txt": "fine\n", rel: "hostile\n"})
    assert tree(tmp_path) == {}  # not even the folders it created


def test_the_tree_writer_does_not_follow_a_link_out_of_its_root(tmp_path):
    from exsce.errors import UsageError
    from exsce.output import write_tree

    (tmp_path / "elsewhere").mkdir()
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / "mujoco").symlink_to("../elsewhere")
    with pytest.raises(UsageError, match="a symbolic link on the way leads out of"):
        write_tree(tmp_path / "out", {"mujoco/x.xml": "<mujoco/>\n"}, prune=())
    assert tree(tmp_path) == {"elsewhere": "dir", "out": "dir", "out/mujoco": "-> ../elsewhere"}


def test_a_link_in_the_report_folder_is_replaced_not_written_through(capsys, tmp_path):
    """The reports were written through links: ``index.html -> ~/.bashrc`` overwrote the target."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep\n")
    report = tmp_path / "report"
    (report / "jobs").mkdir(parents=True)
    (report / "index.html").symlink_to(victim)
    assert bdd_main(["report", str(report)]) == 0
    capsys.readouterr()
    assert victim.read_text() == "keep\n"
    assert not (report / "index.html").is_symlink() and "<html" in (report / "index.html").read_text()


def test_library_writers_refuse_names_that_bypassed_the_loaders(tmp_path):
    """A world or plan built in code, not read by the loaders, still cannot write out of its folder."""
    import dataclasses

    from exsce.env.outputs import write_all
    from exsce.env.world import load_world, write_world
    from exsce.errors import UsageError

    world = load_world(WORLD)
    out = tmp_path / "a" / "out"
    with pytest.raises(UsageError, match="cannot be a file name"):
        write_world(dataclasses.replace(world, name="../../x"), out)
    geom = dataclasses.replace(world.geometry, name="/abs")
    with pytest.raises(UsageError, match="cannot be a file name"):
        write_all(geom, out, ["mjcf"])
    assert tree(tmp_path) == {}


# -- -o: dangling link, missing parents, modes ----------------------------------------------------

ALL = {**FOLDER_COMMANDS, **FILE_COMMANDS, "exsce-bdd run": RUN}


@pytest.mark.parametrize("command", sorted(ALL))
def test_output_through_a_dangling_link_is_exit_2_for_every_command(capsys, tmp_path, command):
    if command == "exsce-gen plot":
        pytest.importorskip("matplotlib")
    here = inputs(tmp_path / "in")
    (tmp_path / "dangling").symlink_to("nowhere")
    before = tree(tmp_path)
    code, err = run(capsys, ALL[command], here, tmp_path / "dangling")
    assert code == 2, err
    assert "dangling" in err and "a symbolic link to 'nowhere', which does not exist" in err, err
    assert len(err.splitlines()) == 1, err
    assert tree(tmp_path) == before


def test_the_installed_script_reports_a_dangling_output_link_without_traceback(tmp_path):
    (tmp_path / "dangling").symlink_to("nowhere")
    script = Path(sys.executable).parent / "exsce-env"
    proc = subprocess.run(
        [str(script), "world", str(WORLD), "-o", str(tmp_path / "dangling")],
        capture_output=True,
        text=True,
        timeout=120,
        check=False,
    )
    assert proc.returncode == 2 and "Traceback" not in proc.stderr, proc.stderr
    assert proc.stderr.startswith(f"exsce-env: error: {tmp_path / 'dangling'}: "), proc.stderr
    assert tree(tmp_path) == {"dangling": "-> nowhere"}


@pytest.mark.parametrize("command", sorted({**FOLDER_COMMANDS, **FILE_COMMANDS}))
def test_missing_parent_folders_are_created_with_the_umask_mode(capsys, tmp_path, umask_027, command):
    """``-o new/sub/OUT``: every command creates ``new/sub`` (as exsce-gen generate did), and every folder
    and file it creates gets the umask's mode (exsce-env's folders were 0700, renamed mkdtemp folders)."""
    if command == "exsce-gen plot":
        pytest.importorskip("matplotlib")
    here = inputs(tmp_path / "in")
    out = tmp_path / "new" / "sub" / ("out.png" if command.endswith("plot") else "out")
    code, err = run(capsys, {**FOLDER_COMMANDS, **FILE_COMMANDS}[command], here, out)
    assert code == 0, err
    assert out.is_dir() if command in FOLDER_COMMANDS else out.is_file()
    created = [tmp_path / "new", *(tmp_path / "new").rglob("*")]
    modes = {p.relative_to(tmp_path).as_posix(): stat.S_IMODE(p.lstat().st_mode) for p in created}
    want = {rel: 0o750 if (tmp_path / rel).is_dir() else 0o640 for rel in modes}
    assert modes == want and len(modes) >= 3
