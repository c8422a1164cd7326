"""zenoh session configuration and the key expressions of the Gen3 HIL.

Key expressions, with ``<prefix>`` = ``exsce/gen3/<robot-id>`` (robot id default ``mock``):

=============================  =========  ====================================================
``<prefix>/command``           pub/sub    bridge → robot: the two command frames of a cycle,
                                          concatenated (128 bytes, layout of the CAN payloads)
``<prefix>/feedback``          pub/sub    robot → bridge: the three feedback frames (192 bytes)
``<prefix>/config``            queryable  robot answers a 16-byte configuration request frame
                                          (0x120 payload) with the reply frame (0x220 payload)
``<prefix>/state``             queryable  robot answers with its state as JSON (q in rad,
                                          unwrapped; frame ids; counters)
``<prefix>/bridge/stats``      queryable  the bridge answers with its counters as JSON
=============================  =========  ====================================================

Sessions are configured explicitly: mode ``peer`` or ``client``, listen / connect endpoints
given by the caller (only ``tcp/127.0.0.1:<port>`` style endpoints are accepted unless the
caller allows others), multicast scouting off, gossip off, TCP only.
"""

from __future__ import annotations

import json
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

from exsce.errors import UsageError

if TYPE_CHECKING:
    import zenoh

DEFAULT_ROBOT_ID = "mock"
_ENDPOINT = re.compile(r"^tcp/(127\.\d{1,3}\.\d{1,3}\.\d{1,3}|localhost|\[::1\]):(\d{1,5})$")
_ROBOT_ID = re.compile(r"^[A-Za-z0-9_.-]+$")


def key_prefix(robot_id: str) -> str:
    """``exsce/gen3/<robot_id>``; the id must be a plain name (no ``/``, ``*``, ``$``)."""
    if not _ROBOT_ID.match(robot_id):
        raise UsageError(f"robot id {robot_id!r}: use letters, digits, '_', '-' or '.'")
    return f"exsce/gen3/{robot_id}"


def keys(robot_id: str) -> dict[str, str]:
    """All key expressions of one robot."""
    p = key_prefix(robot_id)
    return {
        "command": f"{p}/command",
        "feedback": f"{p}/feedback",
        "config": f"{p}/config",
        "state": f"{p}/state",
        "bridge_stats": f"{p}/bridge/stats",
    }


def check_endpoint(endpoint: str, allow_non_loopback: bool = False) -> str:
    """Validate a zenoh endpoint; loopback TCP only unless ``allow_non_loopback``."""
    m = _ENDPOINT.match(endpoint)
    if m and 0 < int(m.group(2)) < 65536:
        return endpoint
    if allow_non_loopback and endpoint.startswith("tcp/"):
        return endpoint
    raise UsageError(f"zenoh endpoint {endpoint!r}: expected tcp/127.0.0.1:<port>")


def make_config(
    mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (), allow_non_loopback: bool = False
) -> zenoh.Config:
    """A ``zenoh.Config``: explicit endpoints, no multicast scouting, no gossip, TCP only."""
    import zenoh

    if mode not in ("peer", "client"):
        raise UsageError(f"zenoh mode {mode!r}: expected peer or client")
    if mode == "client" and not connect:
        raise UsageError("zenoh client mode needs a connect endpoint")
    if not listen and not connect:
        raise UsageError("give a zenoh listen or connect endpoint")
    listen = [check_endpoint(e, allow_non_loopback) for e in listen]
    connect = [check_endpoint(e, allow_non_loopback) for e in connect]
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("listen/endpoints", json.dumps(list(listen)))
    conf.insert_json5("connect/endpoints", json.dumps(list(connect)))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/gossip/enabled", "false")
    conf.insert_json5("transport/link/protocols", json.dumps(["tcp"]))
    # latency over throughput: send each message at once instead of batching up to 1 ms
    conf.insert_json5("transport/link/tx/queue/batching/enabled", "false")
    return conf


def open_session(
    mode: str, listen: Sequence[str] = (), connect: Sequence[str] = (), allow_non_loopback: bool = False
) -> zenoh.Session:
    """Open a zenoh session; an unreachable endpoint (client mode) or a busy port raises UsageError."""
    import zenoh

    conf = make_config(mode, listen, connect, allow_non_loopback)
    try:
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises ZError
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)])
        raise UsageError(f"zenoh session ({mode}; {where}) cannot be opened: {exc}") from exc
