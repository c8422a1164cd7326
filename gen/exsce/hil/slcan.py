"""A fast SLCAN (Lawicel ASCII, CANable-2.0 CAN FD dialect) bus for python-can.

python-can's stock ``slcan`` interface reads one byte per system call (~10 k frames/s), too
slow for a 1 kHz exchange of several frames per cycle. :class:`SlcanFdBus` reads everything
pending in one ``os.read`` and parses whole lines, and it writes all frames of a cycle with
one ``os.write``. It opens a serial device or pseudo-terminal by path, or creates a
pseudo-terminal itself and publishes the slave path as a symbolic link (``pty_link``).

Lines understood: ``tIIIL…`` / ``TIIIIIIIIL…`` (classical), ``bIIIL…`` / ``BIIIIIIIIL…`` (FD
with bit-rate switch), ``dIIIL…`` / ``DIIIIIIIIL…`` (FD without), each ended by ``\\r``; for FD
frames L is the DLC code 0–F. Everything else (adapter commands like ``O``/``C``/``S8``,
acknowledgements, empty lines) is ignored.

Writes never block for long: the descriptor is non-blocking and a write that cannot complete
within ``write_timeout`` (the peer stopped reading and the pty buffer is full) drops the rest
and counts it in ``tx_dropped``; the next write starts with a line end so the peer resyncs,
and does not wait while the peer stays stalled.
A pty the bus creates is mode 0600 (no ``write(1)``/group ``tty`` access); an existing link at
``pty_link`` is replaced only when it dangles (left by a killed bridge).
"""

from __future__ import annotations

import contextlib
import errno
import os
import select
import termios
import time
import tty
from collections import deque
from typing import Any

import can

FD_LEN = (0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64)
_LEN_CODE = {n: i for i, n in enumerate(FD_LEN)}
_HEXDIGITS = "0123456789ABCDEF"


def _fd_code(length: int) -> int:
    for code, n in enumerate(FD_LEN):
        if n >= length:
            return code
    raise ValueError(f"CAN FD payload of {length} bytes (at most 64)")


def encode_line(can_id: int, data: bytes, fd: bool = True, extended: bool = False) -> bytes:
    """One SLCAN line for a frame (FD frames are padded to a legal length with zeros)."""
    n = len(data)
    if fd:
        code = _fd_code(n)
        data = data + bytes(FD_LEN[code] - n)
        head = ("B%08X%X" if extended else "b%03X%X") % (can_id, code)
    else:
        if n > 8:
            raise ValueError("classical CAN frames carry at most 8 bytes")
        head = ("T%08X%d" if extended else "t%03X%d") % (can_id, n)
    return head.encode() + data.hex().upper().encode() + b"\r"


_HEX_DIGITS = frozenset(b"0123456789abcdefABCDEF")


def parse_line(line: bytes) -> tuple[int, bytes, bool, bool] | None:
    """``(id, data, is_fd, is_extended)`` for a frame line (without the ``\\r``), else None."""
    if not line:
        return None
    kind = line[0]
    if kind in b"tbd":
        idlen = 3
    elif kind in b"TBD":
        idlen = 8
    else:
        return None
    try:
        can_id = int(line[1 : 1 + idlen], 16)
        code = int(line[1 + idlen : 2 + idlen], 16)
        is_fd = kind not in b"tT"
        if is_fd:
            n = FD_LEN[code]
        elif code > 8:
            return None
        else:
            n = code
        start = 2 + idlen
        if len(line) < start + 2 * n or not all(c in _HEX_DIGITS for c in line[1 : start + 2 * n]):
            return None  # int() and fromhex() would take signs, spaces and underscores
        data = bytes.fromhex(line[start : start + 2 * n].decode("ascii"))
    except (ValueError, IndexError, UnicodeDecodeError):
        return None
    return can_id, data, is_fd, kind in b"TBD"


def make_raw(fd: int) -> None:
    """Raw 8-bit mode, no echo, no line editing, no CR/NL translation."""
    tty.setraw(fd, termios.TCSANOW)
    attrs = termios.tcgetattr(fd)
    attrs[0] &= ~(termios.ICRNL | termios.IGNCR | termios.INLCR)
    attrs[1] &= ~termios.OPOST
    termios.tcsetattr(fd, termios.TCSANOW, attrs)


class SlcanFdBus(can.BusABC):
    """SLCAN over a serial device or pty with bulk reads (see the module docstring).

    ``channel``: the device path to open, or with ``pty_link`` the path of the symbolic
    link to create to a new pseudo-terminal's slave (then ``channel`` may be None).
    """

    def __init__(
        self, channel: str | None = None, pty_link: str | None = None, write_timeout: float = 0.05, **kwargs: Any
    ) -> None:
        self._fd = -1
        self._slave_fd = -1
        self._link: str | None = None
        self._buf = bytearray()
        self._frames: deque[tuple[int, bytes, bool, bool]] = deque()
        self._resync = False
        self.write_timeout = write_timeout
        self.hangup = False
        self.bad_lines = 0
        self.tx_dropped = 0
        if pty_link:
            if os.path.lexists(pty_link):
                if not os.path.islink(pty_link):
                    raise can.CanInitializationError(f"{pty_link} exists and is not a symbolic link")
                if os.path.exists(pty_link):
                    raise can.CanInitializationError(
                        f"{pty_link} links to {os.readlink(pty_link)}, which exists (another bridge running?);"
                        " remove the link or choose another path"
                    )
                os.unlink(pty_link)  # dangling: left by a bridge that was killed
            master, slave = os.openpty()
            os.fchmod(slave, 0o600)
            make_raw(slave)
            make_raw(master)
            os.set_blocking(master, False)
            self._fd, self._slave_fd = master, slave
            self.slave_path = os.ttyname(slave)
            os.symlink(self.slave_path, pty_link)
            self._link = pty_link
            self.channel_info = f"slcan pty {pty_link} -> {self.slave_path}"
            bus_channel = channel or pty_link
        else:
            if not channel:
                raise can.CanInitializationError("slcan: no device given")
            try:
                fd = os.open(channel, os.O_RDWR | os.O_NOCTTY | os.O_NONBLOCK)
            except OSError as exc:
                raise can.CanInitializationError(f"cannot open {channel}: {exc.strerror}") from exc
            if not os.isatty(fd):
                os.close(fd)
                raise can.CanInitializationError(f"{channel} is not a serial device or pseudo-terminal")
            make_raw(fd)
            with contextlib.suppress(termios.error):
                termios.tcflush(fd, termios.TCIOFLUSH)
            self._fd = fd
            self.slave_path = channel
            self.channel_info = f"slcan {channel}"
            # what a host sends to a USB-CAN adapter: close, 1 Mbit/s, 5 Mbit/s data, open
            self._write(b"C\rS8\rY5\rO\r")
            bus_channel = channel
        super().__init__(channel=bus_channel, **kwargs)
        self._can_protocol = can.CanProtocol.CAN_FD

    # -- raw frame API (used by the bridge; no Message objects) ----------------------------
    def fileno(self) -> int:
        return self._fd

    def _write(self, data: bytes) -> None:
        stalled = self._resync  # the last write was dropped: do not wait again until one gets through
        if self._resync:
            data = b"\r" + data
            self._resync = False
        view = memoryview(data)
        deadline = time.monotonic() + (0.0 if stalled else self.write_timeout)
        while view:
            try:
                n = os.write(self._fd, view)
            except BlockingIOError:
                left = deadline - time.monotonic()
                if left <= 0:
                    self.tx_dropped += 1
                    self._resync = True
                    return
                with contextlib.suppress(InterruptedError):
                    select.select([], [self._fd], [], min(left, 0.01))
                continue
            except OSError as exc:
                raise can.CanOperationError(f"slcan write failed: {exc.strerror}") from exc
            view = view[n:]

    def send_frames(self, frames: list[tuple[int, bytes]]) -> None:
        """Send CAN FD frames ``(id, data)`` with one write."""
        self._write(b"".join(encode_line(i, d) for i, d in frames))

    def _fill(self, timeout: float | None) -> None:
        try:
            r, _, _ = select.select([self._fd], [], [], timeout)
        except InterruptedError:
            return
        if not r:
            return
        try:
            chunk = os.read(self._fd, 65536)
        except BlockingIOError:
            return
        except OSError as exc:
            if exc.errno == errno.EIO:  # the other side of the pty is closed
                self.hangup = True
                time.sleep(min(timeout or 0.01, 0.01))
                return
            raise can.CanOperationError(f"slcan read failed: {exc.strerror}") from exc
        if not chunk:
            self.hangup = True
            time.sleep(min(timeout or 0.01, 0.01))
            return
        self.hangup = False
        buf = self._buf
        buf += chunk
        if b"\a" in chunk or b"\n" in chunk:
            buf[:] = buf.replace(b"\a", b"\r").replace(b"\n", b"\r")
        end = buf.rfind(b"\r")
        if end < 0:
            if len(buf) > 4096:  # garbage without line ends
                self.bad_lines += 1
                buf.clear()
            return
        lines = bytes(buf[:end]).split(b"\r")
        del buf[: end + 1]
        for line in lines:
            frame = parse_line(line)
            if frame is not None:
                self._frames.append(frame)
            elif line and line[0] in b"tTbBdD":
                self.bad_lines += 1

    def recv_frame(self, timeout: float | None = None) -> tuple[int, bytes, bool, bool] | None:
        """The next frame ``(id, data, is_fd, is_extended)`` or None after ``timeout`` seconds."""
        if self._frames:
            return self._frames.popleft()
        deadline = None if timeout is None else time.monotonic() + timeout
        while True:
            left = None if deadline is None else max(0.0, deadline - time.monotonic())
            self._fill(left)
            if self._frames:
                return self._frames.popleft()
            if deadline is not None and time.monotonic() >= deadline:
                return None

    # -- python-can API ---------------------------------------------------------------------
    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        f = self.recv_frame(timeout)
        if f is None:
            return None, False
        can_id, data, is_fd, ext = f
        msg = can.Message(
            timestamp=time.time(),
            arbitration_id=can_id,
            is_extended_id=ext,
            is_fd=is_fd,
            bitrate_switch=is_fd,
            dlc=len(data),
            data=data,
            channel=self.channel_info,
        )
        return msg, False

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._write(encode_line(msg.arbitration_id, bytes(msg.data), fd=msg.is_fd, extended=msg.is_extended_id))

    def shutdown(self) -> None:
        super().shutdown()
        if self._link:
            with contextlib.suppress(OSError):
                os.unlink(self._link)
            self._link = None
        for fd in (self._slave_fd, self._fd):
            if fd >= 0:
                with contextlib.suppress(OSError):
                    os.close(fd)
        self._fd = self._slave_fd = -1
