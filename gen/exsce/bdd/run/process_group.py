"""Signalling a job's process group (the executor, the fork server and the Ray actors share it)."""

from __future__ import annotations

import contextlib
import os


def kill_group(pgid: int, sig: int) -> None:
    """Send ``sig`` to the process group ``pgid``; a group already gone (or not ours) is no error."""
    with contextlib.suppress(ProcessLookupError, PermissionError):
        os.killpg(pgid, sig)
