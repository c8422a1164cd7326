"""The kinova_gen3 robot interface as the generated ``main`` runs it: its configuration bounds
(config files, limits that may only tighten the model's, the watchdog maximum), and, end to end
through ``exsce-hil up`` (real mock, bridge and zenoh on 127.0.0.1), the stop when a foreign
zenoh client takes the robot out of torque mode and the stop when the bridge dies.

The zenoh side of a foreign process is :func:`foreign_zenoh` alone; it holds the run's bridge
credentials (what a process without them can do is the fault trial's, tests/test_hil_faults.py).
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

from exsce.hil import wire
from exsce.hil.zconf import write_credentials
from hil_support import gen3_build

PY = sys.executable
HIL = [PY, "-m", "exsce.hil.cli"]

pytestmark = [
    pytest.mark.skipif(not sys.platform.startswith("linux"), reason="needs Linux pseudo-terminals"),
    pytest.mark.xdist_group("hil-real-time"),  # the real-time HIL files run one after another (conftest)
]


@pytest.fixture(scope="module")
def project(tmp_path_factory) -> dict[str, Path]:
    """`exsce-gen --target kinova_gen3` for the default Gen3 model, built with CMake (once per
    session, shared with the other HIL tests through hil_support)."""
    build = gen3_build(tmp_path_factory)
    return {"dir": build["project_dir"], "main": build["hold_gravity"], "unit": build["project_unit"]}


def run_main(project: dict[str, Path], *args: str, timeout: float = 20) -> subprocess.CompletedProcess:
    """main with a device nobody serves: a configuration it accepts ends at 'cannot open device'."""
    argv = [str(project["main"]), "--device", "/nonexistent/gen3-tty", *args]
    return subprocess.run(argv, capture_output=True, text=True, timeout=timeout)


ACCEPTED = "cannot open device /nonexistent/gen3-tty"


def test_c_unit_tests_with_the_generated_limits(project):
    r = subprocess.run([project["unit"]], capture_output=True, text=True, timeout=60)
    assert r.returncode == 0, r.stderr
    assert "all checks passed" in r.stdout


# -- configuration files -----------------------------------------------------------------------


def test_long_comment_line_stays_a_comment(project, tmp_path):
    # the tail of a 600-character comment used to be read as a line of its own (an option)
    conf = tmp_path / "long.conf"
    conf.write_text("#" + "x" * 509 + "frobnicate = 1\nwatchdog-ms = 100\n")
    r = run_main(project, "--config", str(conf))
    assert r.returncode == 2 and ACCEPTED in r.stderr and "frobnicate" not in r.stderr, r.stderr


def test_over_long_line_is_an_error_with_its_number(project, tmp_path):
    conf = tmp_path / "huge-line.conf"
    conf.write_text("# fine\nwatchdog-ms = 100" + " " * 2000 + "\n")
    r = run_main(project, "--config", str(conf))
    assert r.returncode == 2 and f"{conf}:2: line longer than 1024 characters" in r.stderr, r.stderr
    assert r.stderr.count("\n") == 1  # one line, no partial run


def test_binary_config_is_refused_at_once(project, tmp_path):
    r = run_main(project, "--config", "/dev/zero", timeout=10)  # used to loop forever
    assert r.returncode == 2 and "/dev/zero: not a regular file (a character device)" in r.stderr, r.stderr
    binary = tmp_path / "binary.conf"
    binary.write_bytes(b"watchdog-ms = 100\n\0\0\0")
    r = run_main(project, "--config", str(binary))
    assert r.returncode == 2 and f"{binary}:2: NUL byte 0x00; not a text file" in r.stderr, r.stderr
    big = tmp_path / "big.conf"
    big.write_text("# padding\n" * 7000)
    r = run_main(project, "--config", str(big))
    assert r.returncode == 2 and "larger than 65536 bytes" in r.stderr, r.stderr
    r = run_main(project, "--config", str(tmp_path))
    assert r.returncode == 2 and "not a regular file (a directory)" in r.stderr, r.stderr


def test_a_fifo_as_config_or_trajectory_is_refused_at_once(project, tmp_path):
    """A FIFO nobody writes used to block main in open() forever (timeout-guarded: 10 s)."""
    fifo = tmp_path / "fifo"
    os.mkfifo(fifo)
    r = run_main(project, "--config", str(fifo), timeout=10)
    assert r.returncode == 2 and f"cannot read config file {fifo}: not a regular file (a FIFO)" in r.stderr, r.stderr
    r = run_main(project, "--law", "controller", "--trajectory", str(fifo), timeout=10)
    assert r.returncode == 2 and f"{fifo}: not a regular file (a FIFO, a device or a directory)" in r.stderr, r.stderr


@pytest.mark.parametrize(
    ("line", "ok"),
    [
        ("watchdog-ms = 16", True),
        ("watchdog-ms = 1.6e1", True),
        ("watchdog-ms = 0x10", False),  # was read as 16
        ("watchdog-ms = 0x1p4", False),  # a hexadecimal float, 16
        ("watchdog-ms = +16", False),
        ("watchdog-ms = inf", False),
        ("watchdog-ms = nan", False),
        ("velocity-limits = 1, 1,1,1,1,1,1", True),
        ("velocity-limits = 1,1,1,1,1,1,0x1", False),
        ("rate-hz = 500", True),  # an option of main itself, from the file
        ("rate-hz = 0x1F4", False),
    ],
)
def test_config_numbers_are_decimal(project, tmp_path, line, ok):
    conf = tmp_path / "robot.conf"
    conf.write_text(f"# numbers\n{line}\n")
    r = run_main(project, "--config", str(conf))
    assert r.returncode == 2 and (ACCEPTED in r.stderr) == ok, r.stderr
    if not ok:
        assert r.stderr.startswith(f"gen3_hold: {conf}:2: {line.split()[0]}: expected"), r.stderr


def test_a_config_key_is_set_once(project, gen3_pd, tmp_path):
    """A key twice ('_' and '-' are the same) is an error naming both lines; param once per member."""
    conf = tmp_path / "robot.conf"
    conf.write_text("watchdog-ms = 100\nretransmit-ms = 5\n# again\nwatchdog_ms = 200\n")
    r = run_main(project, "--config", str(conf))
    assert r.returncode == 2 and f"{conf}:4: 'watchdog_ms' is set twice (first on line 1)" in r.stderr, r.stderr
    assert ACCEPTED not in r.stderr
    conf.write_text("watchdog-ms = 100\nretransmit-ms = 5\n")
    assert ACCEPTED in run_main(project, "--config", str(conf)).stderr
    pd = {"main": gen3_pd["main"]}
    conf.write_text("param = kp=1\nparam = kd=0.5\n")
    r = run_main(pd, "--law", "controller", "--config", str(conf))
    assert r.returncode == 2 and ACCEPTED in r.stderr, r.stderr
    conf.write_text("param = kp=1\nparam = kp=2\n")
    r = run_main(pd, "--law", "controller", "--config", str(conf))
    assert r.returncode == 2 and f"{conf}:2: 'param' is set twice (first on line 1)" in r.stderr, r.stderr


# -- limits may only tighten the model's --------------------------------------------------------


def test_generated_robot_conf_is_accepted(project):
    r = run_main(project, "--config", str(project["dir"] / "robot.conf"))
    assert r.returncode == 2 and ACCEPTED in r.stderr, r.stderr
    assert "WARNING" not in r.stderr


@pytest.mark.parametrize(
    ("where", "args", "text", "needle"),
    [
        ("file", (), "torque-limits = 1000,39,39,39,9,9,9\n", "torque-limits: joint 1: 1000 N.m is above the model's"),
        ("file", (), "velocity-limits = 1,1,1,1,1,1,100\n", "joint 7: 100 rad/s is above the model's limit 1.2218"),
        ("cli", ("--torque-limits", "39,39,39,39,9,9,9.5"), "", "command line: torque-limits: joint 7: 9.5 N.m"),
        ("file", (), "watchdog-ms = 600000\n", "watchdog-ms"),
        ("cli", ("--watchdog-ms", "5000"), "", "above the maximum of 1000 ms"),
        ("env", (), "", "EXSCE_GEN3_WATCHDOG_MS: watchdog-ms"),
    ],
)
def test_looser_limits_and_long_watchdogs_are_refused(project, tmp_path, where, args, text, needle):
    conf = tmp_path / "loose.conf"
    conf.write_text(text)
    env = {**os.environ, "EXSCE_GEN3_WATCHDOG_MS": "600000"} if where == "env" else None
    argv = [str(project["main"]), "--device", "/nonexistent/gen3-tty", "--config", str(conf), *args]
    r = subprocess.run(argv, capture_output=True, text=True, timeout=20, env=env)
    assert r.returncode == 2 and needle in r.stderr, r.stderr
    assert "watchdog-ms" in r.stderr or "(model gen3)" in r.stderr  # names the model whose limit it is
    assert ACCEPTED not in r.stderr


def test_loosening_needs_the_loud_flag(project, tmp_path):
    conf = tmp_path / "loose.conf"
    conf.write_text("torque-limits = 50,39,39,39,9,9,9\nwatchdog-ms = 5000\n")
    r = run_main(project, "--config", str(conf), "--allow-loosening-limits")
    assert r.returncode == 2 and ACCEPTED in r.stderr, r.stderr
    assert "WARNING: --allow-loosening-limits" in r.stderr
    assert "joint 1 torque 50 > 39 N.m" in r.stderr and "watchdog 5000 > 1000 ms" in r.stderr
    conf.write_text("allow-loosening-limits = 1\n")  # a file cannot loosen anything
    r = run_main(project, "--config", str(conf))
    assert r.returncode == 2 and "only as the command-line flag" in r.stderr, r.stderr


def test_the_model_limits_are_compiled_into_the_generated_project(tmp_path):
    """A model with its own limits (and joints without): the generated header holds them, with
    the Gen3 hardware limit where the model has none; main built from it refuses more."""
    from exsce.codegen.kinova_gen3 import generate_kinova_gen3_project
    from exsce.model import load_default_model

    cc = shutil.which("gcc") or shutil.which("cc")
    if not cc:
        pytest.skip("a C compiler is needed")
    model = load_default_model()
    joints = list(model.joints)
    movable = [i for i, j in enumerate(joints) if j.dof]
    first, fifth = movable[0], movable[4]
    joints[first] = dataclasses.replace(
        joints[first], limits=dataclasses.replace(joints[first].limits, effort=20.0, velocity=None)
    )
    joints[fifth] = dataclasses.replace(
        joints[fifth], limits=dataclasses.replace(joints[fifth].limits, effort=None, velocity=0.5)
    )
    custom = dataclasses.replace(model, name="tightbot", joints=tuple(joints))
    out = tmp_path / "tight"
    generate_kinova_gen3_project(custom, out)
    header = (out / "robif" / "kinova_gen3" / "exsce_gen3_model_limits.h").read_text()
    assert "#define EXSCE_GEN3_MODEL_TORQUE_LIMITS {20.0, 39.0, 39.0, 39.0, 9.0, 9.0, 9.0}" in header
    assert "#define EXSCE_GEN3_MODEL_VELOCITY_LIMITS {1.3963, 1.3963, 1.3963, 1.3963, 0.5, 1.2218, 1.2218}" in header
    conf = (out / "robot.conf").read_text()
    assert "torque-limits = 20.0,39.0,39.0,39.0,9.0,9.0,9.0" in conf
    assert "velocity-limits = 1.3963,1.3963,1.3963,1.3963,0.5,1.2218,1.2218" in conf
    robif = out / "robif" / "kinova_gen3"
    exe = tmp_path / "tight-main"
    sources = [robif / n for n in ("gen3_hold.c", "exsce_gen3.c", "exsce_gen3_wire.c", "exsce_gen3_slcan.c")]
    sources.append(robif / "exsce_gen3_socketcan.c")
    flags = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic"]
    subprocess.run([cc, *flags, f"-I{robif}", "-o", str(exe), *map(str, sources), "-lm"], check=True, timeout=120)
    tight = {"main": exe}
    r = run_main(tight, "--config", str(out / "robot.conf"))
    assert r.returncode == 2 and ACCEPTED in r.stderr, r.stderr
    r = run_main(tight, "--torque-limits", "39,39,39,39,9,9,9")
    assert r.returncode == 2 and "joint 1: 39 N.m is above the model's limit 20 N.m (model tightbot)" in r.stderr
    r = run_main(tight, "--velocity-limits", "1,1,1,1,0.6,1,1")
    assert r.returncode == 2 and "joint 5: 0.6 rad/s is above the model's limit 0.5 rad/s" in r.stderr


# -- end to end: exsce-hil up -- main ----------------------------------------------------------


@contextlib.contextmanager
def foreign_zenoh(port: int, auth_file: Path, robot_id: str = "mock") -> Iterator[Callable[[str, bytes | None], bytes]]:
    """A foreign process's zenoh session to the HIL of `exsce-hil up --port PORT --auth-file F`:
    a client on 127.0.0.1 that holds the lab's bridge credentials (a process without them is
    refused, see test_hil_faults.py). Yields ``query(name, payload)`` for the robot's
    queryables (``state``, ``config``), returning the reply payload."""
    from exsce.hil.zconf import BRIDGE_USER, client_auth, keys, open_session

    k = keys(robot_id)
    session = open_session("client", connect=[f"tcp/127.0.0.1:{port}"], auth=client_auth(auth_file, BRIDGE_USER))

    def query(name: str, payload: bytes | None = None) -> bytes:
        for reply in session.get(k[name], payload=payload, timeout=2.0):
            return reply.ok.payload.to_bytes()
        raise AssertionError(f"no reply on {k[name]}")

    try:
        yield query
    finally:
        session.close()


def free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class Up:
    """`exsce-hil up --port P --pty-link tty -- main …` in tmp; stopped (with its children) at the end."""

    def __init__(self, tmp: Path, project: dict[str, Path], *main_args: str) -> None:
        self.tmp = tmp
        self.port = free_port()
        self.auth_file = write_credentials(tmp)
        self.out = open(tmp / "up.out", "w")  # noqa: SIM115 - closed in close()
        self.err = open(tmp / "up.err", "w")  # noqa: SIM115
        controller = [str(project["main"]), "--config", str(project["dir"] / "robot.conf"), "--device", "tty"]
        argv = [*HIL, "up", "--port", str(self.port), "--auth-file", str(self.auth_file), "--pty-link", "tty"]
        argv += ["--", *controller, *main_args]
        self.proc = subprocess.Popen(argv, stdout=self.out, stderr=self.err, cwd=tmp, start_new_session=True)

    def text(self, stream: str = "out") -> str:
        return (self.tmp / f"up.{stream}").read_text()

    def children(self) -> list[int]:
        """Pids of mock and bridge, from up's 'mock pid X, bridge pid Y' line."""
        for line in self.text().splitlines():
            if "mock pid" in line:
                return [int(w.strip(",")) for w in line.split() if w.strip(",").isdigit()]
        return []

    def wait_ready(self, timeout: float = 60) -> None:
        deadline = time.monotonic() + timeout
        while "exsce-hil up: ready" not in self.text():
            assert self.proc.poll() is None, self.text() + self.text("err")
            assert time.monotonic() < deadline, "exsce-hil up not ready:\n" + self.text() + self.text("err")
            time.sleep(0.05)

    def result(self) -> dict:
        lines = [line for line in self.text().splitlines() if line.startswith("{")]
        assert lines, self.text() + self.text("err")
        return json.loads(lines[-1])

    def close(self) -> None:
        pids = self.children()
        if self.proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                os.killpg(self.proc.pid, signal.SIGTERM)
            try:
                self.proc.wait(5)
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):
                    os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        for pid in pids:  # mock and bridge run in sessions of their own
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)
        self.out.close()
        self.err.close()


@pytest.fixture
def up_factory(tmp_path):
    started: list[Up] = []

    def start(project: dict[str, Path], *main_args: str) -> Up:
        u = Up(tmp_path, project, *main_args)
        started.append(u)
        return u

    try:
        yield start
    finally:
        for u in started:
            u.close()


def wait_torque_mode(query: Callable[[str, bytes | None], bytes], timeout: float = 30) -> dict:
    """The mock's state once main has run some cycles in torque mode."""
    deadline = time.monotonic() + timeout
    while True:
        state = json.loads(query("state", None))
        torque = state["control_modes"] == [wire.CONTROL_TORQUE] * 7
        if torque and state["servoing_mode"] == wire.SERVOING_LOW_LEVEL and state["steps"] > 20:
            return state
        assert time.monotonic() < deadline, state
        time.sleep(0.05)


# main paced at 200 Hz (5 ms a cycle, far longer than a zenoh query on loopback), for at most
# 20 s: long enough that only the stop under test ends it early
PACED = ("--law", "gravity", "--rate-hz", "200", "--cycles", "4000")


def test_foreign_servoing_switch_stops_main_within_a_few_cycles(project, up_factory):
    up = up_factory(project, *PACED)
    up.wait_ready()
    with foreign_zenoh(up.port, up.auth_file) as query:
        before = wait_torque_mode(query)
        t_state = time.monotonic()
        request = wire.ConfigFrame(4242, wire.OP_SET_SERVOING_MODE, 0, wire.SERVOING_SINGLE_LEVEL, 0)
        reply = wire.ConfigFrame.decode(wire.ID_CFG_REP, query("config", request.encode(wire.ID_CFG_REQ)))
        t0 = time.monotonic()
        assert reply.result == wire.RES_OK  # the mock obeys whoever holds the bridge credentials
    assert up.proc.wait(30) == 9, up.text() + up.text("err")
    elapsed = time.monotonic() - t0
    res = up.result()
    assert res["result"] == "mode" and res["exit"] == 9
    assert res["message"] == "robot left torque mode: servoing mode changed to single-level (2)"
    # frames main sent after the mock's state was read: those paced out while the test sent
    # the request (one at 200 Hz unless this process was slow), the one whose feedback showed
    # the change, and the zero-torque frame of the stop
    in_flight = 1 + math.ceil((t0 - t_state) * 200)
    sent_after = res["stats"]["last_frame_id"] - before["last_frame_id"]
    assert 2 <= sent_after <= in_flight + 2, (sent_after, in_flight, res["stats"], before)
    assert res["tau_cmd_last"] == [0.0] * 7
    assert "robot left torque mode" in up.text("err")
    assert elapsed < 5, elapsed


def test_bridge_killed_is_a_transport_failure_in_words(project, up_factory):
    up = up_factory(project, *PACED)
    up.wait_ready()
    with foreign_zenoh(up.port, up.auth_file) as query:
        wait_torque_mode(query)
    pids = up.children()
    assert len(pids) == 2, up.text()
    os.kill(pids[1], signal.SIGKILL)  # the bridge, which holds the pty master
    assert up.proc.wait(30) == 7, up.text() + up.text("err")
    res = up.result()
    assert res["result"] == "io"
    # whichever of main's next write or read meets the closed pty first
    assert res["message"] in (
        "transport slcan: receive failed: read: device closed by its peer (bridge gone?)",
        "transport slcan: send failed: write: device closed by its peer (bridge gone?)",
    )
    assert "Success" not in up.text("err")
    assert res["tau_cmd_last"] == [0.0] * 7
