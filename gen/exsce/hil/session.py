"""One HIL chain (``exsce-hil up``: mock Gen3 + bridge) started and stopped from Python.

``with HilSession(port, pty_link, q0, work_dir) as hil:`` starts ``exsce-hil up`` on
``tcp/127.0.0.1:<port>`` (explicit loopback endpoints, no multicast scouting) with its own pty
link, waits (bounded) until mock and bridge are ready, and stops everything on exit, also
when the body raises: SIGTERM to ``up`` (which stops mock and bridge), SIGKILL after
``stop_timeout``; then the mock and the bridge (each in its own session) if they outlived ``up``.
``up`` stays in the caller's process group, so whoever kills that group (a sweep interrupted,
a job timed out) stops it too, and mock and bridge exit when ``up``'s pipe to them closes. A
controller runs ``--transport slcan --device <pty_link>``. ``up``'s output is in
``work_dir/hil-up.out|err``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import subprocess
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from types import TracebackType

from exsce.errors import ExsceError

_READY = "exsce-hil up: ready"
_PIDS = "exsce-hil up: mock pid "


class HilSessionError(ExsceError):
    """``exsce-hil up`` did not get ready (the message holds the tail of its output)."""


def _alive(pid: int) -> bool:
    """True while ``pid`` exists and is not a zombie (read from /proc)."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] not in ("Z", "X")


def _is_hil_child(pid: int) -> bool:
    """``pid`` is still an exsce-hil process (not a reused pid)."""
    try:
        return b"exsce.hil.cli" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _signal_pid(pid: int, sig: int) -> None:
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.kill(pid, sig)


def _wait_gone(pids: Sequence[int], timeout: float) -> list[int]:
    deadline = time.monotonic() + timeout
    while True:
        left = [p for p in pids if _alive(p)]
        if not left or time.monotonic() >= deadline:
            return left
        time.sleep(0.02)


class HilSession:
    """``exsce-hil up`` (mock + bridge) on 127.0.0.1:``port`` with the pty link ``pty_link``.

    ``q0``: the mock's initial joint positions (rad); ``wire``: the mock's wire format;
    ``extra``: more ``exsce-hil up`` options (e.g. ``("--fault", "silent-after=500")``).
    """

    def __init__(
        self,
        port: int,
        pty_link: Path | str,
        q0: Sequence[float] | None,
        work_dir: Path | str,
        wire: str = "float64",
        extra: Sequence[str] = (),
        ready_timeout: float = 30.0,
        stop_timeout: float = 5.0,
    ) -> None:
        self.port = int(port)
        self.pty_link = Path(pty_link).absolute()
        self.q0 = None if q0 is None else [float(v) for v in q0]
        self.work_dir = Path(work_dir)
        self.wire = wire
        self.extra = list(extra)
        self.ready_timeout = ready_timeout
        self.stop_timeout = stop_timeout
        self.proc: subprocess.Popen | None = None
        self.mock_pid: int | None = None
        self.bridge_pid: int | None = None
        self.start_s = float("nan")  # seconds from start() until mock and bridge were ready

    @property
    def endpoint(self) -> str:
        return f"tcp/127.0.0.1:{self.port}"

    @property
    def out_path(self) -> Path:
        return self.work_dir / "hil-up.out"

    @property
    def err_path(self) -> Path:
        return self.work_dir / "hil-up.err"

    def command(self) -> list[str]:
        argv = [sys.executable, "-m", "exsce.hil.cli", "up", "--port", str(self.port)]
        argv += ["--pty-link", str(self.pty_link), "--wire", self.wire, "--ready-timeout", repr(self.ready_timeout)]
        if self.q0 is not None:
            argv.append("--q0=" + ",".join(repr(v) for v in self.q0))
        return argv + self.extra

    def start(self) -> HilSession:
        """Start ``up``, wait until mock and bridge are ready; else :class:`HilSessionError` (nothing left running)."""
        if self.proc is not None:
            return self
        self.work_dir.mkdir(parents=True, exist_ok=True)
        t0 = time.monotonic()
        with open(self.out_path, "w") as out, open(self.err_path, "w") as err:
            self.proc = subprocess.Popen(self.command(), stdin=subprocess.DEVNULL, stdout=out, stderr=err)
        try:
            self._wait_ready(t0 + self.ready_timeout + 5.0)
        except BaseException:
            self.stop()
            raise
        self.start_s = time.monotonic() - t0
        return self

    def _text(self) -> str:
        try:
            return self.out_path.read_text(errors="replace")
        except OSError:
            return ""

    def _wait_ready(self, deadline: float) -> None:
        assert self.proc is not None
        while True:
            text = self._text()
            if _PIDS in text and self.mock_pid is None:
                line = text.split(_PIDS, 1)[1].split("\n", 1)[0]
                mock, bridge = line.split(", bridge pid ")
                self.mock_pid, self.bridge_pid = int(mock), int(bridge)
            if _READY in text:
                return
            if self.proc.poll() is not None or time.monotonic() >= deadline:
                why = f"exited with status {self.proc.returncode}" if self.proc.returncode is not None else "timed out"
                tail = "\n".join((text + self.err_path.read_text(errors="replace")).splitlines()[-15:])
                raise HilSessionError(f"exsce-hil up on {self.endpoint} did not get ready ({why}):\n{tail}")
            time.sleep(0.02)

    def pids(self) -> list[int]:
        """``up``, mock and bridge (those known)."""
        pids = [self.proc.pid] if self.proc is not None else []
        return pids + [p for p in (self.mock_pid, self.bridge_pid) if p is not None]

    def lost(self) -> str:
        """Why the chain is no longer whole ("mock exited", ...), or "" while up, mock and bridge run."""
        if self.proc is None:
            return "not started"
        for name, pid in (("mock", self.mock_pid), ("bridge", self.bridge_pid)):
            if pid is not None and not _alive(pid):
                return f"{name} exited"
        if self.proc.poll() is not None:
            return f"exsce-hil up exited with status {self.proc.returncode}"
        return ""

    def stop(self) -> None:
        """Stop ``up`` and its children: SIGTERM, SIGKILL after ``stop_timeout`` (idempotent)."""
        proc = self.proc
        if proc is None:
            return
        if proc.poll() is None:
            with contextlib.suppress(ProcessLookupError):
                proc.send_signal(signal.SIGTERM)
            try:
                proc.wait(self.stop_timeout)
            except subprocess.TimeoutExpired:
                proc.kill()
                proc.wait()
        # mock and bridge have their own sessions: up stops them; if up was killed, they see their
        # stdin close and exit; whatever is left after that gets SIGTERM, then SIGKILL
        children = [p for p in (self.mock_pid, self.bridge_pid) if p is not None and _is_hil_child(p)]
        left = _wait_gone(children, self.stop_timeout)
        for pid in left:
            _signal_pid(pid, signal.SIGTERM)
        for pid in _wait_gone(left, self.stop_timeout):
            _signal_pid(pid, signal.SIGKILL)
        _wait_gone(left, 1.0)
        if os.path.islink(self.pty_link) and not os.path.exists(self.pty_link):
            with contextlib.suppress(OSError):
                os.unlink(self.pty_link)

    def __enter__(self) -> HilSession:
        return self.start()

    def __exit__(
        self, exc_type: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.stop()
