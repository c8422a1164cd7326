"""MuJoCo compiles an MJCF before exsce writes it or reports it written: a refusal is the engine's own message."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from exsce.errors import ModelError, Problem


def mujoco_message(exc: BaseException) -> str:
    """MuJoCo's error text on one line (``Error: repeated name 'world' in body; Element name 'world', ...``)."""
    lines = [line.strip() for line in str(exc).strip().splitlines() if line.strip()]
    return "; ".join(lines) or "cannot compile it"


def compile_mjcf(text: str, assets: Mapping[str, bytes] | None = None, *, file: str = "", node: str = "") -> Any:
    """The ``mujoco.MjModel`` of MJCF ``text`` (``assets``: mesh files by their path relative to the XML).

    Raises :class:`ModelError` ``file: node: MuJoCo cannot load it: <MuJoCo's message>`` when MuJoCo refuses it.
    """
    import mujoco

    try:
        return mujoco.MjModel.from_xml_string(text, dict(assets or {}))
    except ValueError as exc:
        raise ModelError([Problem(file, node, f"MuJoCo cannot load it: {mujoco_message(exc)}")]) from None
