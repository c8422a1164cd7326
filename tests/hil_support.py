"""Shared helpers of the HIL tests (test_hil_chain.py, test_hil_faults.py).

:func:`gen3_build` builds targets/kinova_gen3 and the generated gen3 project once per test
session (memoized); :class:`Procs` starts real processes and stops every one of them.
"""

from __future__ import annotations

import contextlib
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parents[1]
GEN3_SRC = REPO / "targets" / "kinova_gen3"
PY = sys.executable
HIL = [PY, "-m", "exsce.hil.cli"]

_BUILD: dict[str, Path] | None = None


def generate_and_build_gen3(project: Path, options: list[str] | tuple[str, ...] = ()) -> Path:
    """``exsce-gen --target kinova_gen3 OPTIONS -o PROJECT`` and its CMake build (Debug: -O0
    takes a third of the CPU of the default -O3, and the 1 kHz loop has time to spare);
    returns the build folder (its ``main``)."""
    gen = subprocess.run(
        [PY, "-m", "exsce.cli", "--target", "kinova_gen3", *options, "-o", str(project), "-q"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert gen.returncode == 0, gen.stderr
    build = project / "build"
    cfg = ["cmake", "-S", str(project), "-B", str(build), "-DCMAKE_BUILD_TYPE=Debug"]
    subprocess.run(cfg, check=True, capture_output=True, timeout=120)
    r = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    return build


def sample_feedback():
    """A feedback frame set with distinct values in every field (wire codec tests)."""
    from exsce.hil import wire

    return wire.Feedback(
        42,
        [359.75 - 30.0 * j for j in range(7)],
        [1.25 * j for j in range(7)],
        [-2.0 + j for j in range(7)],
        [42] * 7,
        [wire.ST_SERVOING | wire.ST_MOTOR_INDEXED] * 7,
        list(range(7)),
        wire.SERVOING_LOW_LEVEL,
        0x7F,
    )


def gen3_build(tmp_path_factory) -> dict[str, Path]:
    """Build targets/kinova_gen3 (library, gen3_hold, test_gen3_unit) and the generated gen3 project
    (``main`` with the generated gravity compensation) with CMake, once per session."""
    global _BUILD
    if _BUILD is not None:
        return _BUILD
    if not shutil.which("cmake") or not (shutil.which("gcc") or shutil.which("cc")):
        pytest.skip("cmake and a C compiler are needed")
    build = tmp_path_factory.mktemp("gen3-build")
    subprocess.run(["cmake", "-S", str(GEN3_SRC), "-B", str(build)], check=True, capture_output=True)
    r = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    # The main job: `exsce-gen --target kinova_gen3` links the generated gravity compensation
    # into the robot interface's control loop (--law gravity).
    project = tmp_path_factory.mktemp("gen3-project")
    grav = generate_and_build_gen3(project)
    check = grav / "gravity_check"
    cc = shutil.which("gcc") or shutil.which("cc")
    solvers = project / "solvers"
    subprocess.run(
        [
            str(cc),
            "-std=c99",
            "-O2",
            f"-I{solvers / 'include'}",
            "-o",
            str(check),
            str(REPO / "tests" / "hil_c" / "gravity_check.c"),
            str(solvers / "src" / "gen3_gravity.c"),
            "-lm",
        ],
        check=True,
    )
    _BUILD = {
        "hold": build / "gen3_hold",
        "unit": build / "test_gen3_unit",
        "hold_gravity": grav / "main",
        "project_dir": project,
        "project_unit": grav / "robif" / "kinova_gen3" / "test_gen3_unit",
        "robot_conf": project / "robot.conf",
        "gravity_check": check,
    }
    return _BUILD


_PD: dict[str, Path] | None = None


def gen3_pd_build(tmp_path_factory) -> dict[str, Path]:
    """The generated gen3 project with ``--controller pd`` (its trajectory module and the
    controller law of gen3_law.h), built once per session (Debug, like :func:`gen3_build`)."""
    global _PD
    if _PD is not None:
        return _PD
    if not shutil.which("cmake") or not (shutil.which("gcc") or shutil.which("cc")):
        pytest.skip("cmake and a C compiler are needed")
    project = tmp_path_factory.mktemp("gen3-pd-project")
    build = generate_and_build_gen3(project, ["--controller", "pd"])
    _PD = {"main": build / "main", "project_dir": project, "robot_conf": project / "robot.conf"}
    return _PD


_SANITIZED: dict[str, Path] | None = None
SANITIZE = "-fsanitize=address,undefined -fno-sanitize-recover=all -fno-omit-frame-pointer -g -O1"
#: sanitizer reports fail the run: ASan aborts on its first error, UBSan (no recovery) too
SANITIZER_ENV = {"ASAN_OPTIONS": "detect_leaks=1:abort_on_error=0", "UBSAN_OPTIONS": "print_stacktrace=1"}


def gen3_sanitized_build(tmp_path_factory) -> dict[str, Path]:
    """targets/kinova_gen3 (robif, wire codec, SLCAN, gen3_hold, test_gen3_unit) built with
    AddressSanitizer and UBSan, once per session; a skip naming the reason without them."""
    global _SANITIZED
    if _SANITIZED is not None:
        return _SANITIZED
    cc = shutil.which("gcc") or shutil.which("clang")
    if not shutil.which("cmake") or not cc:
        pytest.skip("cmake and gcc or clang are needed")
    probe = tmp_path_factory.mktemp("asan-probe")
    (probe / "p.c").write_text("int main(void) { return 0; }\n")
    r = subprocess.run(
        [cc, *SANITIZE.split(), str(probe / "p.c"), "-o", str(probe / "p")], capture_output=True, text=True
    )
    if r.returncode != 0:
        pytest.skip(f"{cc} cannot build with ASan/UBSan here: {r.stderr.strip().splitlines()[-1:]}")
    build = tmp_path_factory.mktemp("gen3-asan")
    cfg = ["cmake", "-S", str(GEN3_SRC), "-B", str(build), f"-DCMAKE_C_COMPILER={cc}", "-DCMAKE_BUILD_TYPE=Debug"]
    subprocess.run([*cfg, f"-DCMAKE_C_FLAGS={SANITIZE}"], check=True, capture_output=True, timeout=120)
    r = subprocess.run(["cmake", "--build", str(build), "-j2"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stdout + r.stderr
    _SANITIZED = {"hold": build / "gen3_hold", "unit": build / "test_gen3_unit"}
    return _SANITIZED


def assert_no_sanitizer_report(text: str) -> None:
    for marker in ("runtime error:", "AddressSanitizer", "LeakSanitizer"):
        assert marker not in text, text[-4000:]


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie (read from /proc, no signal sent)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def wait_gone(pids: list[int], timeout: float) -> list[int]:
    """Wait until none of ``pids`` is alive; the ones still alive after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        left = [p for p in pids if alive(p)]
        if not left or time.monotonic() >= deadline:
            return left
        time.sleep(0.02)


def kill_pids(pids: list[int]) -> None:
    """SIGKILL whatever of ``pids`` is still alive (clean-up after a failed test)."""
    for pid in pids:
        if alive(pid):
            with contextlib.suppress(ProcessLookupError, PermissionError):
                os.kill(pid, signal.SIGKILL)


class Procs:
    """Processes started by a test; all stopped at the end (SIGTERM, then SIGKILL)."""

    def __init__(self, tmp: Path) -> None:
        self.tmp = tmp
        self.items: list[tuple[subprocess.Popen, object, object]] = []
        self.extra_pids: list[int] = []  # grandchildren (mock, bridge of `up`) to reap at the end

    def start(self, name: str, argv: list, env: dict | None = None, stdin=subprocess.DEVNULL) -> subprocess.Popen:
        out = open(self.tmp / f"{name}.out", "w")  # noqa: SIM115 - closed in stop_all
        err = open(self.tmp / f"{name}.err", "w")  # noqa: SIM115
        p = subprocess.Popen(
            [str(a) for a in argv], stdin=stdin, stdout=out, stderr=err, cwd=self.tmp, env=env, start_new_session=True
        )
        p.name = name  # type: ignore[attr-defined]
        self.items.append((p, out, err))
        return p

    def text(self, name: str, stream: str = "out") -> str:
        return (self.tmp / f"{name}.{stream}").read_text()

    def wait_for(self, proc: subprocess.Popen, needle: str, timeout: float = 30.0) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            if needle in self.text(proc.name):  # type: ignore[attr-defined]
                return
            if proc.poll() is not None:
                break
            time.sleep(0.05)
        raise AssertionError(
            f"{proc.name} not ready (status {proc.poll()}):\n{self.text(proc.name)}\n{self.text(proc.name, 'err')}"  # type: ignore[attr-defined]
        )

    def stop(self, proc: subprocess.Popen, sig: int = signal.SIGTERM, timeout: float = 10.0) -> int:
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(sig)
            try:
                proc.wait(timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        return proc.returncode

    def stop_all(self) -> None:
        for p, out, err in reversed(self.items):
            with contextlib.suppress(ProcessLookupError):
                os.kill(p.pid, signal.SIGCONT)  # a test may have left it stopped
            self.stop(p, timeout=5.0)
            out.close()  # type: ignore[attr-defined]
            err.close()  # type: ignore[attr-defined]
        kill_pids(self.extra_pids)


def result_of(procs: Procs, name: str = "hold") -> dict:
    lines = [line for line in procs.text(name).splitlines() if line.startswith("{")]
    assert lines, procs.text(name) + procs.text(name, "err")
    return json.loads(lines[-1])


def final_json(procs: Procs, name: str, marker: str) -> dict:
    for line in procs.text(name).splitlines():
        if marker in line:
            return json.loads(line.split(marker, 1)[1])
    raise AssertionError(f"{name}: no '{marker}' line in\n{procs.text(name)}\n{procs.text(name, 'err')}")
