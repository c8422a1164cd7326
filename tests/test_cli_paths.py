"""Output paths of every exsce-gen command: clean errors, umask modes, no stale or half-written files."""

from __future__ import annotations

import hashlib
import os
import shutil
import stat
import subprocess
import sys
import tempfile
from collections.abc import Iterator
from pathlib import Path

import pytest

from exsce.cli import main
from exsce.output import MANIFEST

DATA = Path(__file__).resolve().parent / "data" / "broken"
URDF = DATA / "urdf_valid.urdf"  # a valid 2-DoF arm named broken_base
EXSCE_GEN = Path(sys.executable).parent / "exsce-gen"  # the installed console script
LOG = "t,q_j1,qd_j1,tau_j1\n0,0,0,0\n0.001,0.1,0.2,0.3\n"


def exsce_gen(*args: str | Path, user: list[str] | None = None) -> subprocess.CompletedProcess[str]:
    cmd = [*(user or []), str(EXSCE_GEN), *map(str, args)]
    return subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=120)


def files_under(d: Path) -> set[str]:
    return {p.relative_to(d).as_posix() for p in d.rglob("*") if p.is_file()}


def write_commands(target: Path, tmp_path: Path) -> list[list[str]]:
    """Every exsce-gen command that writes a user-named path, writing to ``target``."""
    log = tmp_path / "log.csv"
    log.write_text(LOG, encoding="utf-8")
    commands = [
        ["--target", "print", "-o", str(target)],
        ["--target", "sim", "-o", str(target)],
        ["--target", "kinova_gen3", "-o", str(target)],
        ["inspect", "--dot", str(target)],
        ["import-urdf", str(URDF), "-o", str(target)],
        ["plot", str(log), "-o", str(target)],
    ]
    if shutil.which("dot"):
        commands.append(["inspect", "--svg", str(target)])
    return commands


@pytest.mark.parametrize("where", ["/proc/nope", "afile/sub"])
def test_unwritable_outputs_are_one_message_and_exit_2(capsys, tmp_path, where):
    pytest.importorskip("matplotlib")
    (tmp_path / "afile").write_text("a file, not a folder\n", encoding="utf-8")
    target = Path(where) if where.startswith("/") else tmp_path / where
    for args in write_commands(target, tmp_path):
        assert main([*args, "-q"] if args[0] != "plot" else args) == 2, args
        err = capsys.readouterr().err
        lines = err.splitlines()
        assert len(lines) == 1 and lines[0].startswith(f"exsce-gen: error: {target}"), (args, err)
        assert "<model>" not in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "log.csv"]


def test_installed_script_reports_bad_output_folders_without_traceback(tmp_path):
    (tmp_path / "afile").write_text("x\n", encoding="utf-8")
    for where, reason in (("/proc/nope", "No such file or directory"), (tmp_path / "afile" / "sub", "not a folder")):
        proc = exsce_gen("--target", "print", "-o", where, "-q")
        assert proc.returncode == 2, proc.stderr
        assert proc.stderr.startswith(f"exsce-gen: error: {where}: ") and reason in proc.stderr, proc.stderr
        assert "Traceback" not in proc.stderr and proc.stdout == ""


def test_written_files_follow_the_umask(capsys, tmp_path, umask_027):
    pytest.importorskip("matplotlib")
    log = tmp_path / "log.csv"
    log.write_text(LOG, encoding="utf-8")
    assert main(["inspect", "--dot", str(tmp_path / "tree.dot")]) == 0
    assert main(["import-urdf", str(URDF), "-o", str(tmp_path / "arm.json")]) == 0
    assert main(["plot", str(log), "-o", str(tmp_path / "plot.png")]) == 0
    assert main(["--target", "kinova_gen3", "-o", str(tmp_path / "gen3"), "-q"]) == 0
    capsys.readouterr()
    written = [tmp_path / "tree.dot", tmp_path / "arm.json", tmp_path / "plot.png"]
    written += [p for p in (tmp_path / "gen3").rglob("*") if p.is_file()]
    modes = {p.relative_to(tmp_path).as_posix(): stat.S_IMODE(p.stat().st_mode) for p in written}
    assert modes == dict.fromkeys(modes, 0o640)
    assert tmp_path / "gen3" / MANIFEST in written and len(written) > 40


def test_regenerating_removes_the_files_of_the_earlier_model_only(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["--target", "kinova_gen3", "-o", str(out), "-q"]) == 0
    gen3 = files_under(out)
    assert {"solvers/src/gen3_rne.c", "robot.conf"} <= gen3 and any(r.startswith("robif/") for r in gen3)
    # The user's own files: a build folder (the README's cmake -B out/build), notes, a source
    # next to generated ones.
    user = {"build/CMakeCache.txt", "build/main", "notes.txt", "solvers/src/my_law.c"}
    for rel in user:
        (out / rel).parent.mkdir(parents=True, exist_ok=True)
        (out / rel).write_text("the user's\n", encoding="utf-8")
    assert main(["--target", "print", "--urdf", str(URDF), "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    now = files_under(out)
    assert user <= now
    generated = now - user
    assert not any("gen3" in rel for rel in generated), sorted(generated)
    assert {"CMakeLists.txt", "main.c", "include/broken_base_solvers.h", "src/broken_base_rne.c", MANIFEST} <= generated
    assert not (out / "robif").exists() and not (out / "robot.conf").exists()
    left = sorted(p.relative_to(out / "solvers").as_posix() for p in (out / "solvers").rglob("*"))
    assert left == ["src", "src/my_law.c"]  # emptied generated folders are removed, the user's file kept
    manifest = [ln.split("  ", 1) for ln in (out / MANIFEST).read_text(encoding="utf-8").splitlines() if ln[0] != "#"]
    assert [rel for _, rel in manifest] == sorted(generated - {MANIFEST})
    assert all(digest == hashlib.sha256((out / rel).read_bytes()).hexdigest() for digest, rel in manifest)
    for rel in user:
        assert (out / rel).read_text(encoding="utf-8") == "the user's\n"


def test_a_damaged_manifest_never_removes_files_outside_the_folder(capsys, tmp_path):
    out = tmp_path / "out"
    outside = tmp_path / "precious.txt"
    outside.write_text("keep\n", encoding="utf-8")
    out.mkdir()
    digest = hashlib.sha256(b"keep\n").hexdigest()
    entries = ["../precious.txt", str(outside), "sub/../../precious.txt", "./../precious.txt"]
    (out / MANIFEST).write_text("".join(f"{digest}  {e}\n" for e in entries), encoding="utf-8")
    assert main(["--target", "print", "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    assert outside.read_text(encoding="utf-8") == "keep\n"


def test_a_generated_file_the_user_edited_is_kept(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["--target", "sim", "-o", str(out), "-q"]) == 0
    (out / "robif_sim.c").write_text("/* my changes */\n", encoding="utf-8")
    assert main(["--target", "print", "-o", str(out), "-q"]) == 0
    capsys.readouterr()
    assert (out / "robif_sim.c").read_text(encoding="utf-8") == "/* my changes */\n"
    assert not (out / "robif_sim.h").exists() and not (out / "src" / "gen3_controller.c").exists()
    assert "robif_sim.c" not in (out / MANIFEST).read_text(encoding="utf-8")


def test_a_failed_generation_leaves_the_folder_as_it_was(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(["--target", "print", "--urdf", str(URDF), "-o", str(out), "-q"]) == 0
    before = {rel: (out / rel).read_bytes() for rel in files_under(out)}
    # main.c is written after include/, ir/ and CMakeLists.txt: a folder in its place fails late.
    (out / "main.c").unlink()
    (out / "main.c").mkdir()
    assert main(["--target", "print", "-o", str(out), "-q"]) == 2
    err = capsys.readouterr().err
    assert err.startswith(f"exsce-gen: error: {out / 'main.c'}: is a directory"), err
    del before["main.c"]
    assert {rel: (out / rel).read_bytes() for rel in files_under(out)} == before  # no gen3 file, no temp file
    assert (out / "main.c").is_dir()


def test_generating_into_a_new_nested_folder_that_fails_removes_the_folders(capsys, tmp_path):
    # An output folder that cannot be completed (a file where a generated folder goes) is removed again.
    out = tmp_path / "new" / "out"
    out.mkdir(parents=True)
    (out / "include").write_text("in the way\n", encoding="utf-8")
    assert main(["--target", "print", "-o", str(out), "-q"]) == 2
    assert "include exists and is not a folder" in capsys.readouterr().err
    assert files_under(tmp_path) == {"new/out/include"}
    assert sorted(p.name for p in out.iterdir()) == ["include"]


@pytest.fixture
def shared_tmp() -> Iterator[Path]:
    """A folder another user may enter (pytest's tmp_path is private to root)."""
    d = Path(tempfile.mkdtemp(prefix="exsce-paths-"))
    d.chmod(0o755)
    try:
        yield d
    finally:
        for p in [d, *d.rglob("*")]:
            if p.is_dir():
                p.chmod(0o755)
        shutil.rmtree(d)


def test_permission_denied_paths_exit_2_without_traceback(shared_tmp):
    if os.geteuid() == 0:
        if shutil.which("setpriv") is None:
            pytest.skip("running as root without setpriv: cannot try a path root may not write")
        user = ["setpriv", "--reuid=65534", "--regid=65534", "--clear-groups"]
    else:
        user = []
    locked = shared_tmp / "locked"
    locked.mkdir()
    unreadable = shared_tmp / "model.json"
    unreadable.write_text("{}", encoding="utf-8")
    unreadable.chmod(0o000)
    unreadable_urdf = shared_tmp / "arm.urdf"
    shutil.copy(URDF, unreadable_urdf)
    unreadable_urdf.chmod(0o000)
    private = shared_tmp / "private"
    private.mkdir()
    locked.chmod(0o555)  # nobody else may write here
    private.chmod(0o700)  # nobody else may even look inside
    cases = [
        (("--target", "print", "-o", locked / "out", "-q"), locked / "out"),
        (("--target", "print", "-o", private / "out", "-q"), private / "out"),
        (("inspect", "--dot", locked / "tree.dot"), locked / "tree.dot"),
        (("inspect", "--dot", private / "tree.dot"), private / "tree.dot"),
        (("import-urdf", URDF, "-o", locked / "arm.json"), locked / "arm.json"),
        (("validate", unreadable), unreadable),
        (("inspect", "--urdf", unreadable_urdf), unreadable_urdf),
        (("import-urdf", unreadable_urdf, "-o", shared_tmp / "arm.json"), unreadable_urdf),
    ]
    for args, path in cases:
        proc = exsce_gen(*args, user=user)
        assert proc.returncode == 2, (args, proc.stderr)
        assert "Traceback" not in proc.stderr and "ermission denied" in proc.stderr, (args, proc.stderr)
        assert proc.stderr.startswith(f"exsce-gen: error: {path}"), (args, proc.stderr)
        assert len(proc.stderr.splitlines()) == 1, proc.stderr
    locked.chmod(0o755)
    assert list(locked.iterdir()) == []


def test_a_pipe_as_output_is_written_into_not_replaced(capsys, tmp_path):
    fifo = tmp_path / "tree.fifo"
    os.mkfifo(fifo)
    reader = os.open(fifo, os.O_RDONLY | os.O_NONBLOCK)  # so that the writer's open() does not block
    try:
        assert main(["inspect", "--dot", str(fifo)]) == 0
        received = os.read(reader, 1 << 16)
    finally:
        os.close(reader)
    capsys.readouterr()
    assert received.startswith(b"digraph") and stat.S_ISFIFO(fifo.lstat().st_mode)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tree.fifo"]


def test_a_link_as_output_writes_its_target(capsys, tmp_path):
    (tmp_path / "real.dot").write_text("old\n", encoding="utf-8")
    (tmp_path / "link.dot").symlink_to("real.dot")
    assert main(["inspect", "--dot", str(tmp_path / "link.dot")]) == 0
    capsys.readouterr()
    assert (tmp_path / "link.dot").is_symlink()
    assert (tmp_path / "real.dot").read_text(encoding="utf-8").startswith("digraph")


def test_skip_reasons_name_reference_data_relative_to_the_repository():
    from codegen_support import reference_path
    from conftest import REPO, reference

    for helper in (reference, reference_path):
        with pytest.raises(pytest.skip.Exception) as skipped:
            helper("no-such-model", "robot.urdf")
        assert "../shared/reference/no-such-model/robot.urdf" in skipped.value.msg
        assert str(REPO.parent) not in skipped.value.msg
