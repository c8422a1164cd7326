"""``exsce-hil``: the mock Gen3, the CAN⇄zenoh bridge and a one-command demo.

    exsce-hil mock   [--listen tcp/127.0.0.1:7447] [--robot-id mock] [--auth-file FILE] [--watchdog-ms 100] ...
    exsce-hil bridge --device PATH | --pty-link PATH | --can socketcan --device can0
                     [--connect tcp/127.0.0.1:7447] [--auth-file FILE --user bridge]
    exsce-hil up     [--port 7447] [--pty-link ./exsce-gen3-tty] [--world W] [-- COMMAND ...]
    exsce-hil setpoint --q q1,...,q7 [--connect tcp/127.0.0.1:7447] [--auth-file FILE --user operator]

Endpoints default to the environment variables EXSCE_HIL_LISTEN / EXSCE_HIL_CONNECT, then to
tcp/127.0.0.1:7447; the credentials file to EXSCE_HIL_AUTH_FILE. ``up`` generates fresh
credentials per run (docs/hil-security.md). Exit status 2 on bad input (unknown device,
unreachable endpoint, no robot, refused credentials).
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shlex
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Sequence
from typing import cast

from exsce.errors import ExsceError, UsageError

DEFAULT_PORT = 7447
_SECURITY = "see docs/hil-security.md"


def _floats7(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected 7 comma-separated numbers, got {text!r}") from exc
    if len(values) != 7:
        raise argparse.ArgumentTypeError(f"expected 7 comma-separated numbers, got {len(values)}")
    return values


def _port(text: str) -> int:
    try:
        port = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a TCP port number, got {text!r}") from None
    if not 0 < port < 65536:
        raise argparse.ArgumentTypeError(f"expected a TCP port 1..65535, got {port}")
    return port


def _positive(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a positive number, got {text!r}")
    return value


def _count(text: str) -> int:
    """A whole number >= 0 (fault injection periods: 0 = never)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}") from None
    if value < 0:
        raise argparse.ArgumentTypeError(f"expected a whole number >= 0, got {text!r}")
    return value


def _seconds(text: str) -> float:
    """A finite number of seconds >= 0."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected seconds >= 0, got {text!r}") from None
    if not 0 <= value < float("inf"):
        raise argparse.ArgumentTypeError(f"expected seconds >= 0, got {text!r}")
    return value


def _nonnegative_ms(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected milliseconds, got {text!r}") from None
    if not 0 <= value <= 600000:
        raise argparse.ArgumentTypeError(f"expected 0..600000 ms, got {text!r}")
    return value


def _robot_id(text: str) -> str:
    from exsce.hil.zconf import key_prefix

    try:
        key_prefix(text)
    except UsageError as exc:
        raise argparse.ArgumentTypeError(exc.problems[0].message) from None
    return text


def _fault(text: str) -> tuple[str, int]:
    from exsce.hil.mock import parse_fault

    try:
        return parse_fault(text)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("exsce")
    except PackageNotFoundError:
        from exsce import __version__

        return __version__


def _zenoh_args(p: argparse.ArgumentParser, mode: str, listen: bool) -> None:
    g = p.add_argument_group("zenoh (loopback only, no multicast scouting)")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default=mode, help=f"session mode (default {mode})")
    g.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", help="listen endpoint, repeatable")
    g.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", help="connect endpoint, repeatable")
    g.add_argument(
        "--robot-id",
        type=_robot_id,
        default=os.environ.get("EXSCE_HIL_ROBOT_ID", "mock"),
        help="key prefix exsce/gen3/<id> (default mock, or EXSCE_HIL_ROBOT_ID)",
    )
    g.add_argument(
        "--auth-file",
        default=os.environ.get("EXSCE_HIL_AUTH_FILE") or None,
        metavar="FILE",
        help="credentials file of user:password lines, mode 0600 (default EXSCE_HIL_AUTH_FILE); without it"
        f" the session is unauthenticated and any local process may use the robot ({_SECURITY})",
    )
    p.set_defaults(_listen_default=listen)


def _endpoints(args: argparse.Namespace) -> tuple[list[str], list[str]]:
    default = f"tcp/127.0.0.1:{DEFAULT_PORT}"
    listen = args.listen
    connect = args.connect
    if listen is None and connect is None:
        if args._listen_default:
            listen = [os.environ.get("EXSCE_HIL_LISTEN", default)]
        else:
            connect = [os.environ.get("EXSCE_HIL_CONNECT", default)]
    return list(listen or []), list(connect or [])


def _fault_help() -> str:
    from exsce.hil.mock import FAULTS

    names = "; ".join(f"{name}=N: {text}" for name, (text, _) in FAULTS.items())
    return f"fault injection after N stepped command frames, repeatable: {names}"


_MOCK_EPILOG = """robot-side watchdog: while in low-level servoing with actuators in torque mode, no cyclic command
(or configuration request) for --watchdog-ms trips it: torques off, joints braked, every actuator
in torque mode reports a major fault (fault bank A bit 0x4) until the faults are cleared; the
state query shows watchdog_tripped. 0 turns it off.
authentication: with --auth-file the mock admits only sessions whose user:password is in the
file; users of --bridge-user may command the robot, users of --operator-user may publish set-points
(targets the bridge forwards to the controller), users of --monitor-user may only query state.
"""


_WORLD_HELP = (
    "an exsce-env world file whose robot is the embedded Gen3: the mock simulates it in MuJoCo (mount, floor plan,"
    " objects, doors; timestep = --dt) instead of the generated dynamics, starts at its robot's q0 unless --q0, and"
    " its state query adds the world's state (exsce.hil.world_dynamics)"
)
_WORLD_LOG_HELP = (
    "with --world: a CSV row per stepped command frame (frame id, MuJoCo time, the gripper, the free bodies' poses)"
    " at PATH and the robot-world contacts of each step at PATH with .contacts.csv (exsce.hil.world_dynamics)"
)
_WIRE_HELP = (
    "wire format of the Gen3 frames: float64 (wire version 1, default) or float32 (version 2, Kortex's float32 "
    "position/torque); the controller must use the same (main --wire), a mismatch fails its connect"
)


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exsce-hil", description="Kinova Gen3 hardware-in-the-loop: mock, bridge, demo")
    p.add_argument("--version", action="version", version=f"exsce-hil {_version()}", help="print the version and exit")
    sub = p.add_subparsers(
        dest="command", required=True, metavar="{mock,bridge,up,setpoint}", help="the command to run"
    )

    m = sub.add_parser(
        "mock",
        help="run the lock-step mock Gen3 behind zenoh",
        description="Run the lock-step mock Gen3 behind zenoh.",
        epilog=_MOCK_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    _zenoh_args(m, "peer", listen=True)
    m.add_argument("--dt", type=_positive, default=1e-3, help="integration step per command frame, s (default 0.001)")
    m.add_argument("--q0", type=_floats7, default=None, help="initial joint positions, 7 comma-separated values in rad")
    m.add_argument("--gravity-compensated", action="store_true", help="actuators add the model's gravity torques")
    m.add_argument("--following-error-deg", type=float, default=5.0, help="fault threshold, 0 = off (default 5)")
    m.add_argument("--model", action="append", default=None, metavar="FILE", help="JSON-LD model files (default: Gen3)")
    m.add_argument("--world", metavar="FILE", help=_WORLD_HELP)
    m.add_argument("--world-log", metavar="PATH", help=_WORLD_LOG_HELP)
    m.add_argument(
        "--watchdog-ms",
        type=_nonnegative_ms,
        default=100.0,
        help="robot-side watchdog: no cyclic command for this long in torque mode → torque off, brake, fault"
        " (default 100, 0 = off)",
    )
    m.add_argument("--fault", type=_fault, action="append", default=[], metavar="NAME=N", help=_fault_help())
    m.add_argument("--wire", choices=("float64", "float32"), default="float64", help=_WIRE_HELP)
    m.add_argument(
        "--bridge-user",
        action="append",
        default=None,
        metavar="USER",
        help="with --auth-file: a user allowed to command the robot, repeatable (default bridge)",
    )
    m.add_argument(
        "--monitor-user",
        action="append",
        default=None,
        metavar="USER",
        help="with --auth-file: a user allowed to query state and bridge statistics only, repeatable (default monitor)",
    )
    m.add_argument(
        "--operator-user",
        action="append",
        default=None,
        metavar="USER",
        help="with --auth-file: a user allowed to publish set-points, repeatable (default: operator, if the file"
        " has that user; else nobody)",
    )
    m.add_argument(
        "--exit-on-stdin-eof", action="store_true", help="stop when standard input closes (exsce-hil up uses it)"
    )

    b = sub.add_parser(
        "bridge",
        help="relay CAN FD frames (python-can) to and from zenoh",
        description="Relay CAN FD frames (python-can) to and from zenoh. Cyclic commands whose frame id does not"
        " follow the controller's lock-step sequence are rejected and counted (rejected_sequence).",
    )
    b.add_argument("--can", choices=("slcan", "socketcan"), default="slcan", help="python-can side (default slcan)")
    b.add_argument("--device", help="slcan: serial device or pty slave path; socketcan: interface name")
    b.add_argument("--pty-link", help="slcan: create a pty (mode 0600) and publish its slave at this path")
    _zenoh_args(b, "client", listen=False)
    b.add_argument("--user", default="bridge", help="with --auth-file: the user to authenticate as (default bridge)")
    b.add_argument(
        "--wait-robot",
        type=_seconds,
        default=5.0,
        help="seconds to wait for the robot at start (default 5, 0 = no wait)",
    )
    b.add_argument(
        "--config-timeout", type=_positive, default=0.5, help="zenoh query timeout for config requests, s (default 0.5)"
    )
    for name in ("drop-feedback", "corrupt-feedback", "duplicate-feedback", "stale-feedback", "drop-command"):
        b.add_argument(
            f"--{name}-every", type=_count, default=0, metavar="N", help=f"fault injection: {name} every Nth cycle"
        )
    b.add_argument(
        "--exit-on-stdin-eof", action="store_true", help="stop when standard input closes (exsce-hil up uses it)"
    )

    u = sub.add_parser(
        "up",
        help="start mock and bridge (authenticated); run a controller or print the device to give it",
        description="Start the mock Gen3 and the bridge on 127.0.0.1 with fresh zenoh credentials (a 0600 file in a"
        " private temporary directory, removed at exit), then run COMMAND or wait for SIGINT/SIGTERM. SIGINT and"
        " SIGTERM are forwarded to COMMAND; the exit status is COMMAND's, else 128+signal. Mock and bridge stop"
        " when up ends in any way, even SIGKILL.",
    )
    u.add_argument("--port", type=_port, default=DEFAULT_PORT, help="zenoh port on 127.0.0.1 (default 7447)")
    u.add_argument("--pty-link", default="./exsce-gen3-tty", help="pty link path to create (default ./exsce-gen3-tty)")
    u.add_argument("--robot-id", type=_robot_id, default="mock", help="key prefix exsce/gen3/<id> (default mock)")
    u.add_argument(
        "--gravity-compensated", action="store_true", help="the mock's actuators add the model's gravity torques"
    )
    u.add_argument("--q0", type=_floats7, default=None, help="initial joint positions, 7 comma-separated values in rad")
    u.add_argument("--world", metavar="FILE", help="the mock's " + _WORLD_HELP)
    u.add_argument("--world-log", metavar="PATH", help="the mock's " + _WORLD_LOG_HELP)
    u.add_argument(
        "--ready-timeout", type=_positive, default=30.0, help="seconds to wait for mock and bridge (default 30)"
    )
    u.add_argument(
        "--watchdog-ms",
        type=_nonnegative_ms,
        default=100.0,
        help="the mock's robot-side watchdog, ms (default 100, 0 = off)",
    )
    u.add_argument("--fault", type=_fault, action="append", default=[], metavar="NAME=N", help="mock " + _fault_help())
    u.add_argument("--wire", choices=("float64", "float32"), default="float64", help="the mock's " + _WIRE_HELP)
    auth = u.add_mutually_exclusive_group()
    auth.add_argument(
        "--auth-file",
        metavar="FILE",
        help="use this credentials file (users bridge and monitor, optionally operator; mode 0600) instead of"
        " generating one",
    )
    auth.add_argument(
        "--no-auth",
        action="store_true",
        help=f"no zenoh authentication: any local process may command the robot ({_SECURITY})",
    )
    u.add_argument(
        "--stop-timeout", type=_positive, default=5.0, help="seconds COMMAND gets after a forwarded signal (default 5)"
    )
    u.add_argument(
        "controller",
        nargs=argparse.REMAINDER,
        metavar="-- COMMAND ...",
        help="run this controller command once mock and bridge are ready, then stop them and exit with its status",
    )
    _setpoint_parser(sub)
    return p


def _setpoint_parser(sub) -> None:
    sp = sub.add_parser(
        "setpoint",
        help="publish a joint-space target for the running controller (…/setpoint)",
        description="Publish one joint-space target on exsce/gen3/<id>/setpoint (JSON, version 1: see"
        " exsce.hil.setpoint). The bridge checks it and forwards it to the controller, which moves there along its"
        " rate-limited trajectory. The target must be within the position limits of the model (--model; main"
        " refuses it otherwise). Waits for the bridge to subscribe, then for its verdict (from …/bridge/stats);"
        " exit status 0 accepted and forwarded (main applies it if it runs --law controller), 2 refused (bad input,"
        " outside the limits, no bridge, credentials, or rejected by the bridge).",
    )
    sp.add_argument(
        "--q",
        type=_floats7,
        required=True,
        help="the target: 7 comma-separated joint positions in rad (--q=-0.1,... when it starts with a minus)",
    )
    sp.add_argument(
        "--seq", type=int, default=None, help="sequence number, above the last one (default: wall clock in µs)"
    )
    _zenoh_args(sp, "client", listen=False)
    sp.add_argument("--user", default="operator", help="with --auth-file: the user to publish as (default operator)")
    sp.add_argument(
        "--model",
        action="append",
        default=None,
        metavar="FILE",
        help="JSON-LD model files of main's model, whose position limits the target must be within (default: Gen3)",
    )
    sp.add_argument(
        "--wait", type=_positive, default=5.0, help="seconds to wait for the bridge and its verdict (default 5)"
    )


def _cmd_setpoint(args: argparse.Namespace) -> int:
    from exsce.hil.setpoint import SetpointError, check_position_limits, encode, publish
    from exsce.hil.zconf import client_auth, open_session
    from exsce.model import load_default_model, load_model

    seq = args.seq if args.seq is not None else time.time_ns() // 1000
    model = load_model([os.path.abspath(f) for f in args.model]).model if args.model else load_default_model()
    try:
        payload = encode(seq, args.q)
        check_position_limits(args.q, model)
    except SetpointError as exc:
        raise UsageError(str(exc)) from None
    auth = client_auth(args.auth_file, args.user) if args.auth_file else None
    if auth is None:
        _warn_no_auth("setpoint")
    listen, connect = _endpoints(args)
    session = open_session(args.zenoh_mode, listen, connect, auth=auth)
    try:
        verdict = publish(session, args.robot_id, seq, payload, args.wait)
    finally:
        session.close()
    print(f"exsce-hil setpoint: {verdict}", flush=True)
    return 0


def _warn_no_auth(command: str) -> None:
    print(
        f"exsce-hil {command}: warning: no --auth-file: zenoh is unauthenticated, any local process can command"
        f" and reconfigure the robot ({_SECURITY})",
        file=sys.stderr,
        flush=True,
    )


def _cmd_mock(args: argparse.Namespace) -> int:
    from exsce.hil.mock import MockGen3, serve
    from exsce.hil.zconf import BRIDGE_USER, MONITOR_USER, robot_auth
    from exsce.model import load_default_model, load_model

    auth = None
    if args.auth_file:
        bridge_users = args.bridge_user or [BRIDGE_USER]
        monitor_users = args.monitor_user or [MONITOR_USER]
        auth = robot_auth(args.auth_file, args.robot_id, bridge_users, monitor_users, args.operator_user)
    elif args.bridge_user or args.monitor_user or args.operator_user:
        raise UsageError("--bridge-user / --monitor-user / --operator-user need --auth-file")
    model = load_model([os.path.abspath(f) for f in args.model]).model if args.model else load_default_model()
    q0, dynamics = args.q0, None
    if args.world:
        from exsce.hil.world_dynamics import WorldDynamics, load_mock_world

        if args.model:
            raise UsageError("--world brings its robot (the embedded Gen3): give --world or --model, not both")
        world = load_mock_world(args.world)
        dynamics = WorldDynamics(world, args.dt)
        q0 = q0 if q0 is not None else world.q0
        if args.world_log:
            try:
                dynamics.open_log(args.world_log)
            except OSError as exc:
                raise UsageError(f"--world-log {args.world_log}: {exc.strerror}") from None
    elif args.world_log:
        raise UsageError("--world-log: needs --world")
    mock = MockGen3(
        model,
        dt=args.dt,
        q0=q0,
        dynamics=dynamics,
        gravity_compensated=args.gravity_compensated,
        following_error_deg=args.following_error_deg,
        watchdog_s=args.watchdog_ms / 1000.0,
        faults=args.fault,
        wire_format=args.wire,
    )
    listen, connect = _endpoints(args)
    if auth is None:
        _warn_no_auth("mock")
    return serve(mock, args.robot_id, args.zenoh_mode, listen, connect, auth=auth, stop_on_eof=args.exit_on_stdin_eof)


def _cmd_bridge(args: argparse.Namespace) -> int:
    from exsce.hil.bridge import Faults, serve
    from exsce.hil.zconf import client_auth

    if args.device and args.pty_link:
        raise UsageError("give either --device or --pty-link")
    auth = client_auth(args.auth_file, args.user) if args.auth_file else None
    faults = Faults(
        drop_feedback_every=args.drop_feedback_every,
        corrupt_feedback_every=args.corrupt_feedback_every,
        duplicate_feedback_every=args.duplicate_feedback_every,
        drop_command_every=args.drop_command_every,
        stale_feedback_every=args.stale_feedback_every,
    )
    listen, connect = _endpoints(args)
    if auth is None:
        _warn_no_auth("bridge")
    return serve(
        args.can,
        args.device,
        args.pty_link,
        args.robot_id,
        args.zenoh_mode,
        listen,
        connect,
        faults,
        wait_robot=args.wait_robot,
        config_timeout=args.config_timeout,
        auth=auth,
        stop_on_eof=args.exit_on_stdin_eof,
    )


def _child_args(proc: subprocess.Popen) -> list[str]:
    """The command line of a child started by ``_cmd_up`` (always a list of str)."""
    return cast(list[str], proc.args)


def _wait_line(proc: subprocess.Popen, needle: str, timeout: float, stop: threading.Event) -> str | None:
    """Forward the child's stdout to ours; the first line containing needle (None on ``stop``)."""
    found: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        assert proc.stdout is not None
        try:
            for line in proc.stdout:
                sys.stdout.write(line)
                sys.stdout.flush()
                if not found and needle in line:
                    found.append(line)
                    ready.set()
        except (OSError, ValueError):
            pass
        ready.set()

    threading.Thread(target=pump, daemon=True).start()
    deadline = time.monotonic() + timeout
    while not ready.wait(0.05):
        if stop.is_set():
            return None
        if time.monotonic() >= deadline:
            break
    if not found:
        cmd = _child_args(proc)
        raise UsageError(f"child {cmd[3] if len(cmd) > 3 else cmd} did not get ready")
    return found[0]


def stop_process(proc: subprocess.Popen, timeout: float = 5.0, sig: int = signal.SIGTERM) -> None:
    """``sig`` (SIGTERM), then SIGKILL after ``timeout`` s: a child started by exsce-hil (or a benchmark) is gone."""
    if proc.poll() is None:
        try:
            proc.send_signal(sig)
            proc.send_signal(signal.SIGCONT)  # a stopped child handles the signal only once continued
            proc.wait(timeout)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()
        except ProcessLookupError:
            proc.wait()
    if proc.stdin is not None:
        with contextlib.suppress(OSError):
            proc.stdin.close()


def _status(returncode: int) -> int:
    """A child's exit status as a shell reports it (128+N when killed by signal N)."""
    return 128 - returncode if returncode < 0 else returncode


def _up_auth(args: argparse.Namespace) -> tuple[str | None, str | None]:
    """(credentials file, private directory to remove at exit) for ``up``."""
    from exsce.hil.zconf import robot_auth, write_credentials

    if args.no_auth:
        _warn_no_auth("up")
        return None, None
    if args.auth_file:
        path = os.path.abspath(args.auth_file)
        robot_auth(path, args.robot_id)  # checks the file: mode, format, users bridge and monitor
        return path, None
    private = tempfile.mkdtemp(prefix="exsce-hil-")  # mode 0700
    return str(write_credentials(private)), private


def _cmd_up(args: argparse.Namespace) -> int:
    from exsce.hil.zconf import read_credentials

    endpoint = f"tcp/127.0.0.1:{args.port}"
    stop = threading.Event()
    received: list[int] = []

    def on_signal(signum: int, _frame: object) -> None:
        received.append(signum)
        stop.set()

    controller = [a for a in args.controller if a != "--"] if args.controller else []
    # a closed terminal (SIGHUP) stops the run as cleanly as SIGINT/SIGTERM: children stopped, the
    # run's private credentials folder removed; the handlers are in place before that folder exists
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGHUP):
        signal.signal(signum, on_signal)
    if args.world_log and not args.world:
        raise UsageError("--world-log: needs --world")
    if args.world:  # refused before anything starts (exit 2 naming the world file)
        from exsce.hil.world_dynamics import load_mock_world

        load_mock_world(args.world)
    auth_file, private = _up_auth(args)
    py = [sys.executable, "-m", "exsce.hil.cli"]
    auth_args = ["--auth-file", auth_file] if auth_file else []
    env = {k: v for k, v in os.environ.items() if k != "EXSCE_HIL_AUTH_FILE"}
    mock_cmd = [*py, "mock", "--listen", endpoint, "--robot-id", args.robot_id, *auth_args, "--exit-on-stdin-eof"]
    mock_cmd += ["--watchdog-ms", repr(args.watchdog_ms), "--wire", args.wire]
    for name, n in args.fault:
        mock_cmd += ["--fault", f"{name}={n}"]
    if args.gravity_compensated:
        mock_cmd.append("--gravity-compensated")
    if args.q0:
        mock_cmd += ["--q0", ",".join(map(repr, args.q0))]
    if args.world:
        mock_cmd += ["--world", os.path.abspath(args.world)]
    if args.world_log:
        mock_cmd += ["--world-log", os.path.abspath(args.world_log)]
    bridge_cmd = [*py, "bridge", "--pty-link", args.pty_link, "--connect", endpoint, "--robot-id", args.robot_id]
    bridge_cmd += [*auth_args, "--exit-on-stdin-eof"]
    children: list[subprocess.Popen] = []

    def start(argv: list[str]) -> subprocess.Popen | None:
        # stdin: a pipe up never writes to; its end-of-file (up gone, even by SIGKILL) stops the child
        proc = subprocess.Popen(
            argv, stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True, start_new_session=True, env=env
        )
        children.append(proc)
        return proc if _wait_line(proc, "ready", args.ready_timeout, stop) is not None else None

    try:
        mock = start(mock_cmd)
        bridge = start(bridge_cmd) if mock is not None else None
        if mock is None or bridge is None:
            return 128 + received[0]
        print(f"exsce-hil up: mock pid {mock.pid}, bridge pid {bridge.pid}", flush=True)
        if auth_file:
            removed = "; removed at exit" if private else ""
            users = ", ".join(read_credentials(auth_file))
            print(f"exsce-hil up: zenoh credentials in {auth_file} (users {users}{removed})", flush=True)
        if controller:  # up runs it: nothing for the user to start
            print(f"exsce-hil up: ready; running {shlex.join(controller)}", flush=True)
            return _run_controller(controller, received, args.stop_timeout)
        print(
            f"exsce-hil up: ready; run the controller with: --transport slcan --device {args.pty_link}",
            flush=True,
        )
        while not stop.wait(0.2):
            for c in children:
                if c.poll() is not None:
                    print(f"exsce-hil up: child {_child_args(c)[3]} exited with status {c.returncode}", file=sys.stderr)
                    return 1
        return 128 + received[0]
    finally:
        for c in reversed(children):
            stop_process(c)
        # a bridge that was SIGKILLed could not remove its link: remove it if it dangles
        if os.path.islink(args.pty_link) and not os.path.exists(args.pty_link):
            with contextlib.suppress(OSError):
                os.unlink(args.pty_link)
        if private:
            shutil.rmtree(private, ignore_errors=True)


def _run_controller(controller: list[str], received: list[int], stop_timeout: float) -> int:
    """Run COMMAND; forward SIGINT/SIGTERM to it; its exit status (128+N if it died of signal N)."""
    try:
        proc = subprocess.Popen(controller)
    except OSError as exc:
        print(f"exsce-hil up: error: cannot run {controller[0]}: {exc.strerror}", file=sys.stderr)
        return 2
    forwarded = 0
    deadline = None
    while True:
        try:
            return _status(proc.wait(0.05))
        except subprocess.TimeoutExpired:
            pass
        if len(received) > forwarded:
            for signum in received[forwarded:]:
                with contextlib.suppress(OSError):
                    proc.send_signal(signum)
            forwarded = len(received)
            deadline = deadline or time.monotonic() + stop_timeout
        if deadline is not None and time.monotonic() >= deadline:
            print(f"exsce-hil up: {controller[0]} did not stop within {stop_timeout:g} s; killing it", file=sys.stderr)
            proc.kill()
            proc.wait()
            return 128 + received[0]


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "mock":
            return _cmd_mock(args)
        if args.command == "bridge":
            return _cmd_bridge(args)
        if args.command == "setpoint":
            return _cmd_setpoint(args)
        return _cmd_up(args)
    except ExsceError as exc:
        text = "; ".join(p.render() for p in exc.problems)
        print(f"exsce-hil {args.command}: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
