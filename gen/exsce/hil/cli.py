"""``exsce-hil``: the mock Gen3, the CAN⇄zenoh bridge and a one-command demo.

    exsce-hil mock   [--listen tcp/127.0.0.1:7447] [--robot-id mock] [--dt 0.001] [--q0 ...]
    exsce-hil bridge --device PATH | --pty-link PATH | --can socketcan --device can0
                     [--connect tcp/127.0.0.1:7447]
    exsce-hil up     [--port 7447] [--pty-link ./exsce-gen3-tty]

Endpoints default to the environment variables EXSCE_HIL_LISTEN / EXSCE_HIL_CONNECT, then to
tcp/127.0.0.1:7447. Exit status 2 on bad input (unknown device, unreachable endpoint, no robot).
"""

from __future__ import annotations

import argparse
import os
import signal
import subprocess
import sys
import threading
from collections.abc import Sequence
from typing import cast

from exsce.errors import ExsceError, UsageError

DEFAULT_PORT = 7447


def _floats7(text: str) -> list[float]:
    try:
        values = [float(x) for x in text.split(",")]
    except ValueError as exc:
        raise argparse.ArgumentTypeError(f"expected 7 comma-separated numbers, got {text!r}") from exc
    if len(values) != 7:
        raise argparse.ArgumentTypeError(f"expected 7 comma-separated numbers, got {len(values)}")
    return values


def _zenoh_args(p: argparse.ArgumentParser, mode: str, listen: bool) -> None:
    g = p.add_argument_group("zenoh (loopback only, no multicast scouting)")
    g.add_argument("--zenoh-mode", choices=("peer", "client"), default=mode, help=f"session mode (default {mode})")
    g.add_argument("--listen", action="append", default=None, metavar="ENDPOINT", help="listen endpoint, repeatable")
    g.add_argument("--connect", action="append", default=None, metavar="ENDPOINT", help="connect endpoint, repeatable")
    g.add_argument(
        "--robot-id", default=os.environ.get("EXSCE_HIL_ROBOT_ID", "mock"), help="key prefix exsce/gen3/<id>"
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


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="exsce-hil", description="Kinova Gen3 hardware-in-the-loop: mock, bridge, demo")
    sub = p.add_subparsers(dest="command", required=True)

    m = sub.add_parser("mock", help="run the lock-step mock Gen3 behind zenoh")
    _zenoh_args(m, "peer", listen=True)
    m.add_argument("--dt", type=float, default=1e-3, help="integration step per command frame, s (default 0.001)")
    m.add_argument("--q0", type=_floats7, default=None, help="initial joint positions, 7 values in rad")
    m.add_argument("--gravity-compensated", action="store_true", help="actuators add the model's gravity torques")
    m.add_argument("--following-error-deg", type=float, default=5.0, help="fault threshold, 0 = off (default 5)")
    m.add_argument("--model", action="append", default=None, metavar="FILE", help="JSON-LD model files (default: Gen3)")

    b = sub.add_parser("bridge", help="relay CAN FD frames (python-can) to and from zenoh")
    b.add_argument("--can", choices=("slcan", "socketcan"), default="slcan", help="python-can side (default slcan)")
    b.add_argument("--device", help="slcan: serial device or pty slave path; socketcan: interface name")
    b.add_argument("--pty-link", help="slcan: create a pty and publish its slave at this path")
    _zenoh_args(b, "client", listen=False)
    b.add_argument("--wait-robot", type=float, default=5.0, help="seconds to wait for the robot at start (default 5)")
    b.add_argument("--config-timeout", type=float, default=0.5, help="zenoh query timeout for config requests, s")
    for name in ("drop-feedback", "corrupt-feedback", "duplicate-feedback", "stale-feedback", "drop-command"):
        b.add_argument(
            f"--{name}-every", type=int, default=0, metavar="N", help=f"fault injection: {name} every Nth cycle"
        )

    u = sub.add_parser("up", help="start mock and bridge; print the device to give the C program")
    u.add_argument("--port", type=int, default=DEFAULT_PORT, help="zenoh port on 127.0.0.1 (default 7447)")
    u.add_argument("--pty-link", default="./exsce-gen3-tty", help="pty link path to create (default ./exsce-gen3-tty)")
    u.add_argument("--robot-id", default="mock")
    u.add_argument("--gravity-compensated", action="store_true")
    u.add_argument("--q0", default=None, help="initial joint positions, 7 comma-separated values in rad")
    u.add_argument("--ready-timeout", type=float, default=30.0)
    u.add_argument(
        "controller",
        nargs=argparse.REMAINDER,
        metavar="-- COMMAND ...",
        help="run this controller command once mock and bridge are ready, then stop them and exit with its status",
    )
    return p


def _cmd_mock(args: argparse.Namespace) -> int:
    from exsce.hil.mock import MockGen3, serve
    from exsce.model import load_default_model, load_model

    model = load_model([os.path.abspath(f) for f in args.model]).model if args.model else load_default_model()
    if not args.dt > 0:
        raise UsageError("--dt must be positive")
    mock = MockGen3(
        model,
        dt=args.dt,
        q0=args.q0,
        gravity_compensated=args.gravity_compensated,
        following_error_deg=args.following_error_deg,
    )
    listen, connect = _endpoints(args)
    return serve(mock, args.robot_id, args.zenoh_mode, listen, connect)


def _cmd_bridge(args: argparse.Namespace) -> int:
    from exsce.hil.bridge import Faults, serve

    if args.device and args.pty_link:
        raise UsageError("give either --device or --pty-link")
    faults = Faults(
        drop_feedback_every=args.drop_feedback_every,
        corrupt_feedback_every=args.corrupt_feedback_every,
        duplicate_feedback_every=args.duplicate_feedback_every,
        drop_command_every=args.drop_command_every,
        stale_feedback_every=args.stale_feedback_every,
    )
    listen, connect = _endpoints(args)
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
    )


def _child_args(proc: subprocess.Popen) -> list[str]:
    """The command line of a child started by ``_cmd_up`` (always a list of str)."""
    return cast(list[str], proc.args)


def _wait_line(proc: subprocess.Popen, needle: str, timeout: float) -> str:
    """Forward the child's stdout to ours; return the first line containing needle."""
    found: list[str] = []
    ready = threading.Event()

    def pump() -> None:
        assert proc.stdout is not None
        for line in proc.stdout:
            sys.stdout.write(line)
            sys.stdout.flush()
            if not found and needle in line:
                found.append(line)
                ready.set()
        ready.set()

    threading.Thread(target=pump, daemon=True).start()
    ready.wait(timeout)
    if not found:
        cmd = _child_args(proc)
        raise UsageError(f"child {cmd[3] if len(cmd) > 3 else cmd} did not get ready")
    return found[0]


def stop_process(proc: subprocess.Popen) -> None:
    """SIGTERM, then SIGKILL after 5 s: a child started by exsce-hil (or a benchmark) is gone."""
    if proc.poll() is None:
        proc.send_signal(signal.SIGTERM)
        try:
            proc.wait(5)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def _cmd_up(args: argparse.Namespace) -> int:
    endpoint = f"tcp/127.0.0.1:{args.port}"
    py = [sys.executable, "-m", "exsce.hil.cli"]
    mock_cmd = [*py, "mock", "--listen", endpoint, "--robot-id", args.robot_id]
    if args.gravity_compensated:
        mock_cmd.append("--gravity-compensated")
    if args.q0:
        mock_cmd += ["--q0", args.q0]
    bridge_cmd = [*py, "bridge", "--pty-link", args.pty_link, "--connect", endpoint, "--robot-id", args.robot_id]
    stop = threading.Event()
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())
    children: list[subprocess.Popen] = []
    try:
        mock = subprocess.Popen(mock_cmd, stdout=subprocess.PIPE, text=True, start_new_session=True)
        children.append(mock)
        _wait_line(mock, "ready", args.ready_timeout)
        bridge = subprocess.Popen(bridge_cmd, stdout=subprocess.PIPE, text=True, start_new_session=True)
        children.append(bridge)
        _wait_line(bridge, "ready", args.ready_timeout)
        print(f"exsce-hil up: mock pid {mock.pid}, bridge pid {bridge.pid}", flush=True)
        print(
            f"exsce-hil up: ready; run the controller with: --transport slcan --device {args.pty_link}",
            flush=True,
        )
        controller = [a for a in args.controller if a != "--"] if args.controller else []
        if controller:
            try:
                return subprocess.run(controller, check=False).returncode
            except OSError as exc:
                print(f"exsce-hil up: error: cannot run {controller[0]}: {exc.strerror}", file=sys.stderr)
                return 2
        while not stop.wait(0.2):
            for c in children:
                if c.poll() is not None:
                    print(f"exsce-hil up: child {_child_args(c)[3]} exited with status {c.returncode}", file=sys.stderr)
                    return 1
        return 0
    finally:
        for c in reversed(children):
            stop_process(c)


def main(argv: Sequence[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        if args.command == "mock":
            return _cmd_mock(args)
        if args.command == "bridge":
            return _cmd_bridge(args)
        return _cmd_up(args)
    except ExsceError as exc:
        text = "; ".join(p.message for p in exc.problems)
        print(f"exsce-hil {args.command}: error: {text}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    sys.exit(main())
