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
``<prefix>/setpoint``          pub/sub    operator → bridge: a joint-space target for the
                                          controller (JSON, :mod:`exsce.hil.setpoint`); the
                                          bridge forwards accepted ones as CAN frame 0x230
``<prefix>/gripper/command``   pub/sub    bridge → robot: the gripper command frame (0x112,
                                          24 bytes, :class:`exsce.hil.wire.GripperFrame`)
``<prefix>/gripper/feedback``  pub/sub    robot → bridge: the gripper feedback frame (0x213)
=============================  =========  ====================================================

Sessions are configured explicitly: mode ``peer`` or ``client``, listen / connect endpoints
given by the caller (only ``tcp/127.0.0.1:<port>`` style endpoints are accepted unless the
caller allows others), multicast scouting off, gossip off, TCP only, admin space off.

Authentication and access control (``docs/hil-security.md``): a credentials file holds
``user:password`` lines (zenoh's ``transport/auth/usrpwd`` dictionary format, mode 0600).
The mock (the listening side) authenticates every session against it and applies an ACL
with default deny: users of the *bridge* role may publish commands, receive feedback and
query configuration/state; users of the *operator* role may publish set-points (and query
state and bridge statistics); users of the *monitor* role may only query state and bridge
statistics. A session without valid credentials cannot connect at all.
"""

from __future__ import annotations

import json
import os
import re
import secrets
import stat
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

from exsce.errors import UsageError

if TYPE_CHECKING:
    import zenoh

DEFAULT_ROBOT_ID = "mock"
BRIDGE_USER = "bridge"
MONITOR_USER = "monitor"
OPERATOR_USER = "operator"
_USER = re.compile(r"^[A-Za-z0-9_.-]{1,64}$")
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
        "setpoint": f"{p}/setpoint",
        "gripper_command": f"{p}/gripper/command",
        "gripper_feedback": f"{p}/gripper/feedback",
    }


def check_endpoint(endpoint: str, allow_non_loopback: bool = False) -> str:
    """Validate a zenoh endpoint; loopback TCP only unless ``allow_non_loopback``."""
    m = _ENDPOINT.match(endpoint)
    if m and 0 < int(m.group(2)) < 65536:
        return endpoint
    if allow_non_loopback and endpoint.startswith("tcp/"):
        return endpoint
    raise UsageError(f"zenoh endpoint {endpoint!r}: expected tcp/127.0.0.1:<port>")


@dataclass(frozen=True)
class Auth:
    """zenoh user/password authentication of one session (and the ACL of the listening side).

    ``user``/``password``: what this session presents when it connects; ``dictionary_file``:
    the credentials it checks connecting sessions against; ``acl``: zenoh ``access_control``.
    """

    user: str | None = None
    password: str | None = None
    dictionary_file: str | None = None
    acl: dict | None = field(default=None, hash=False)

    def usrpwd(self) -> dict[str, str]:
        out = {}
        if self.user is not None and self.password is not None:
            out = {"user": self.user, "password": self.password}
        if self.dictionary_file:
            out["dictionary_file"] = self.dictionary_file
        return out


def read_credentials(path: str | os.PathLike[str]) -> dict[str, str]:
    """The ``user:password`` lines of a credentials file; it must not be readable by others."""
    name = os.fspath(path)
    try:
        st = os.stat(name)
        text = Path(name).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise UsageError(f"credentials file {name}: cannot read: {getattr(exc, 'strerror', None) or exc}") from exc
    if st.st_mode & 0o077:
        raise UsageError(
            f"credentials file {name}: readable by others (mode {stat.S_IMODE(st.st_mode):04o}); chmod 600 it"
        )
    users: dict[str, str] = {}
    for n, line in enumerate(text.splitlines(), 1):
        if not line.strip() or line.lstrip().startswith("#"):
            continue
        user, sep, password = line.partition(":")
        if not sep or not _USER.match(user) or not password or password != password.strip():
            raise UsageError(f"credentials file {name}: line {n}: expected user:password (user of [A-Za-z0-9_.-])")
        if user in users:
            raise UsageError(f"credentials file {name}: line {n}: user {user!r} given twice")
        users[user] = password
    if not users:
        raise UsageError(f"credentials file {name}: no user:password line")
    return users


def write_credentials(
    directory: str | os.PathLike[str], users: Sequence[str] = (BRIDGE_USER, MONITOR_USER, OPERATOR_USER)
) -> Path:
    """A new credentials file ``users`` (mode 0600) in ``directory`` with a random password per user."""
    path = Path(directory) / "users"
    fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    with os.fdopen(fd, "w", encoding="utf-8") as f:
        f.writelines(f"{u}:{secrets.token_urlsafe(24)}\n" for u in users)
    return path


def client_auth(path: str | os.PathLike[str], user: str) -> Auth:
    """Authentication as ``user`` with the password from the credentials file ``path``."""
    users = read_credentials(path)
    if user not in users:
        raise UsageError(f"credentials file {os.fspath(path)}: no user {user!r}")
    return Auth(user=user, password=users[user])


def robot_acl(
    robot_id: str, bridge_users: Sequence[str], monitor_users: Sequence[str], operator_users: Sequence[str] = ()
) -> dict:
    """The robot side's zenoh ``access_control``: default deny; bridge, monitor and operator roles.

    Set-points: only an operator's ``put`` on ``…/setpoint`` comes in, and it goes out only to a
    bridge (which declared the subscriber); a monitor's or anyone else's is dropped here."""
    k = keys(robot_id)

    def rule(rid: str, flow: str, messages: list[str], names: list[str]) -> dict:
        return {"id": rid, "permission": "allow", "flows": [flow], "messages": messages, "key_exprs": names}

    bridge_rules = [
        rule("bridge-commands", "ingress", ["put"], [k["command"], k["gripper_command"]]),
        rule("bridge-feedback-sub", "ingress", ["declare_subscriber"], [k["feedback"], k["gripper_feedback"]]),
        rule("bridge-feedback", "egress", ["put"], [k["feedback"], k["gripper_feedback"]]),
        rule("bridge-queries", "ingress", ["query"], [k["config"], k["state"]]),
        rule("bridge-replies", "egress", ["reply"], [k["config"], k["state"]]),
        rule("bridge-robot-decl", "egress", ["declare_subscriber"], [k["command"], k["gripper_command"]]),
        rule("bridge-robot-qbl", "egress", ["declare_queryable"], [k["config"], k["state"]]),
        rule("bridge-stats-qbl", "ingress", ["declare_queryable"], [k["bridge_stats"]]),
        rule("bridge-stats-query", "egress", ["query"], [k["bridge_stats"]]),
        rule("bridge-stats-reply", "ingress", ["reply"], [k["bridge_stats"]]),
        rule("bridge-setpoint-sub", "ingress", ["declare_subscriber"], [k["setpoint"]]),
        rule("bridge-setpoint", "egress", ["put"], [k["setpoint"]]),
    ]
    monitor_rules = [
        rule("monitor-queries", "ingress", ["query"], [k["state"], k["bridge_stats"]]),
        rule("monitor-replies", "egress", ["reply"], [k["state"], k["bridge_stats"]]),
        rule("monitor-qbl", "egress", ["declare_queryable"], [k["state"], k["bridge_stats"]]),
    ]
    operator_rules = [
        rule("operator-setpoint", "ingress", ["put"], [k["setpoint"]]),
        rule("operator-setpoint-decl", "egress", ["declare_subscriber"], [k["setpoint"]]),
        rule("operator-queries", "ingress", ["query"], [k["state"], k["bridge_stats"]]),
        rule("operator-replies", "egress", ["reply"], [k["state"], k["bridge_stats"]]),
        rule("operator-qbl", "egress", ["declare_queryable"], [k["state"], k["bridge_stats"]]),
    ]
    subjects = []
    policies = []
    if bridge_users:
        subjects.append({"id": "bridge", "usernames": list(bridge_users)})
        policies.append({"rules": [r["id"] for r in bridge_rules], "subjects": ["bridge"]})
    if monitor_users:
        subjects.append({"id": "monitor", "usernames": list(monitor_users)})
        policies.append({"rules": [r["id"] for r in monitor_rules], "subjects": ["monitor"]})
    if operator_users:
        subjects.append({"id": "operator", "usernames": list(operator_users)})
        policies.append({"rules": [r["id"] for r in operator_rules], "subjects": ["operator"]})
    return {
        "enabled": True,
        "default_permission": "deny",
        "rules": bridge_rules + monitor_rules + operator_rules,
        "subjects": subjects,
        "policies": policies,
    }


def robot_auth(
    path: str | os.PathLike[str],
    robot_id: str,
    bridge_users: Sequence[str] = (BRIDGE_USER,),
    monitor_users: Sequence[str] = (MONITOR_USER,),
    operator_users: Sequence[str] | None = None,
) -> Auth:
    """The robot side: check connecting sessions against ``path``; the ACL of :func:`robot_acl`.

    ``operator_users`` None: the user ``operator`` if the file has one, else nobody (a file
    written before the operator role existed keeps working; nobody may publish set-points)."""
    users = read_credentials(path)
    if operator_users is None:
        operator_users = (OPERATOR_USER,) if OPERATOR_USER in users else ()
    for role, names in (("bridge", bridge_users), ("monitor", monitor_users), ("operator", operator_users)):
        for u in names:
            if u not in users:
                raise UsageError(f"credentials file {os.fspath(path)}: no user {u!r} (the {role} role)")
    acl = robot_acl(robot_id, bridge_users, monitor_users, operator_users)
    return Auth(dictionary_file=os.path.abspath(path), acl=acl)


def make_config(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    allow_non_loopback: bool = False,
    auth: Auth | None = None,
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
    conf.insert_json5("adminspace/enabled", "false")
    if auth is not None:
        if auth.usrpwd():
            conf.insert_json5("transport/auth/usrpwd", json.dumps(auth.usrpwd()))
        if auth.acl is not None:
            conf.insert_json5("access_control", json.dumps(auth.acl))
    return conf


def open_session(
    mode: str,
    listen: Sequence[str] = (),
    connect: Sequence[str] = (),
    allow_non_loopback: bool = False,
    auth: Auth | None = None,
) -> zenoh.Session:
    """Open a zenoh session; an unreachable endpoint (client mode), a busy port or credentials the
    other side refuses raise UsageError."""
    import zenoh

    conf = make_config(mode, listen, connect, allow_non_loopback, auth)
    try:
        return zenoh.open(conf)
    except Exception as exc:  # zenoh raises ZError
        where = ", ".join([*(f"listen {e}" for e in listen), *(f"connect {e}" for e in connect)])
        hint = f" (as user {auth.user!r}: are the credentials right?)" if auth and auth.user else ""
        text = str(exc).split("  at /", 1)[0].split(" at /root/", 1)[0].strip()
        raise UsageError(f"zenoh session ({mode}; {where}) cannot be opened{hint}: {text}") from exc
