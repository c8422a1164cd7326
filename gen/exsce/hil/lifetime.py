"""Process lifetime of the HIL services: stop on SIGTERM/SIGINT, and die with the parent.

``exsce-hil up`` starts the mock and the bridge with a pipe as standard input and never
writes to it. When ``up`` ends in any way (even ``kill -9``) the kernel closes the write
end, the child reads end-of-file and stops cleanly (the bridge removes its pty link).
"""

from __future__ import annotations

import contextlib
import os
import signal
import sys
import threading
from typing import TextIO


def stop_on_signals(stop: threading.Event) -> None:
    """SIGTERM and SIGINT set ``stop`` (the service then shuts down in order)."""
    signal.signal(signal.SIGTERM, lambda *_: stop.set())
    signal.signal(signal.SIGINT, lambda *_: stop.set())


def stop_on_stdin_eof(stop: threading.Event) -> threading.Thread:
    """A daemon thread that sets ``stop`` once standard input reaches end-of-file (or fails)."""

    def watch() -> None:
        try:
            stream = sys.stdin.buffer
            while os.read(stream.fileno(), 4096):
                pass
        except (OSError, ValueError, AttributeError):
            pass
        stop.set()

    t = threading.Thread(target=watch, name="stdin-eof", daemon=True)
    t.start()
    return t


def say(out: TextIO, text: str) -> None:
    """Print a status line; if the reader is gone (``up`` killed), drop this and later output."""
    try:
        print(text, file=out, flush=True)
    except (OSError, ValueError):
        with contextlib.suppress(OSError, ValueError):
            devnull = os.open(os.devnull, os.O_WRONLY)
            os.dup2(devnull, out.fileno())
            os.close(devnull)
