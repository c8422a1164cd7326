"""Reading untrusted input files: UTF-8 text, bounded JSON, and typed access to JSON values.

Every problem is an :class:`~exsce.errors.ExsceError` of the caller's class, placed at
``file:line:column`` where the text has one (a byte that is not UTF-8, a JSON syntax error,
nesting deeper than :data:`MAX_JSON_DEPTH`, a non-finite number) and at ``file: node`` for a
JSON value of the wrong type (:class:`Checker`).
"""

from __future__ import annotations

import json
import math
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from exsce.errors import ExsceError, ModelError, Problem

#: The one message for a directory given where a model file is expected (JSON-LD or URDF).
DIRECTORY_MESSAGE = "is a directory, not a model file"
#: Deepest nesting of JSON arrays and objects accepted in an input file (models use fewer than 10).
MAX_JSON_DEPTH = 64
#: Tokens that change the nesting: whole strings (skipped; an unterminated one runs to the end) and brackets.
_NESTING = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?|[\[\]{}]')


def file_problem(path: Path, absent: str = "not found") -> str | None:
    """None if ``path`` is a regular file; else ``absent``, or why the OS could not even look it up (a name from an
    untrusted file may be longer than the file system allows: ``Path.is_file`` raises there instead of saying no)."""
    try:
        return None if path.is_file() else absent
    except OSError as exc:
        return f"cannot be read ({exc.strerror or exc})"


def position(text: str, offset: int) -> tuple[int, int]:
    """(line, column), both from 1, of character ``offset`` of ``text``."""
    line = text.count("\n", 0, offset) + 1
    return line, offset - (text.rfind("\n", 0, offset) + 1) + 1


def decode(data: bytes, file: str, error: type[ExsceError] = ModelError) -> str:
    """``data`` as UTF-8 text; a byte that is not UTF-8 is an ``error`` at its ``file:line:column``."""
    try:
        return data.decode("utf-8")
    except UnicodeDecodeError as exc:
        before = data[: exc.start].decode("utf-8")
        line, col = position(before, len(before))
        bad = data[exc.start]
        raise error([Problem(f"{file}:{line}:{col}", "", f"not UTF-8 text (byte 0x{bad:02x})")]) from None


def read_text(path: Path | str, error: type[ExsceError] = ModelError) -> str:
    """The UTF-8 text of ``path`` (see :func:`decode`); an :class:`OSError` is the caller's to report."""
    return decode(Path(path).read_bytes(), str(path), error)


class _BadNumber(ValueError):
    """A number literal that is not a finite double (raised by the parser's hooks)."""


def _non_finite(literal: str) -> float:
    raise _BadNumber(literal)


def _finite_float(literal: str) -> float:
    value = float(literal)
    if not math.isfinite(value):
        raise _BadNumber(literal)
    return value


def _bounded_int(literal: str) -> int:
    if len(literal) > 300:  # beyond any double: no input needs it (and int() of 4300 digits is refused)
        raise _BadNumber(literal)
    return int(literal)


def loads(text: str, file: str, error: type[ExsceError] = ModelError) -> Any:
    """Parse JSON ``text`` of ``file``: standard JSON only (no ``NaN``/``Infinity``, no number that
    overflows to infinity), nested at most :data:`MAX_JSON_DEPTH` deep."""
    depth = 0
    for m in _NESTING.finditer(text):
        token = m.group()
        if token in "[{":
            depth += 1
            if depth > MAX_JSON_DEPTH:
                line, col = position(text, m.start())
                raise error([Problem(f"{file}:{line}:{col}", "", f"nested deeper than {MAX_JSON_DEPTH} levels")])
        elif token in "]}":
            depth -= 1
    try:
        return json.loads(text, parse_constant=_non_finite, parse_float=_finite_float, parse_int=_bounded_int)
    except json.JSONDecodeError as exc:
        raise error([Problem(f"{file}:{exc.lineno}:{exc.colno}", "", f"not valid JSON: {exc.msg}")]) from None
    except _BadNumber as exc:  # the literal; its first place outside a string
        literal = str(exc)
        found = re.compile(r'"[^"\\]*(?:\\.[^"\\]*)*"?|' + re.escape(literal) + r"(?![\w.+-])")
        at = next((m.start() for m in found.finditer(text) if not m.group().startswith('"')), 0)
        line, col = position(text, at)
        shown = literal if len(literal) <= 30 else literal[:27] + "..."
        msg = f"{shown}: not a finite number (JSON has no NaN or infinity)"
        raise error([Problem(f"{file}:{line}:{col}", "", msg)]) from None


def read_json(path: Path | str, error: type[ExsceError] = ModelError) -> Any:
    """The JSON document of ``path`` (see :func:`loads`); an :class:`OSError` is the caller's to report."""
    return loads(read_text(path, error), str(path), error)


def _number(v: Any) -> bool:
    """Whether ``v`` is a JSON number that is a finite double (not a bool)."""
    if isinstance(v, float):
        return math.isfinite(v)
    return isinstance(v, int) and not isinstance(v, bool) and abs(v) < 2**1023


def _show(value: Any) -> str:
    text = json.dumps(value)
    return text if len(text) <= 60 else text[:57] + "..."


class Checker:
    """Typed reads of JSON values of one file, collecting one problem per bad value (``file: node: message``)."""

    def __init__(self, file: Path | str) -> None:
        self.file = str(file)
        self.problems: list[Problem] = []

    def error(self, node: str, message: str) -> None:
        self.problems.append(Problem(self.file, node, message))

    def obj(self, node: str, value: Any) -> dict[str, Any]:
        """``value`` if it is a JSON object, else ``{}`` (and a problem)."""
        if not isinstance(value, dict):
            self.error(node, f"must be a JSON object, not {_show(value)}")
            return {}
        return value

    def items(self, node: str, value: Any) -> list[Any]:
        """``value`` if it is a JSON array, else ``[]`` (and a problem)."""
        if not isinstance(value, list):
            self.error(node, f"must be a JSON array, not {_show(value)}")
            return []
        return value

    def text(self, node: str, value: Any, default: str) -> str:
        """``value`` if it is a string, ``default`` when it is missing (None), else a problem."""
        if value is None:
            return default
        if not isinstance(value, str):
            self.error(node, f"must be a string, not {_show(value)}")
            return default
        return value

    def flag(self, node: str, value: Any, default: bool = False) -> bool:
        """``value`` if it is true or false, ``default`` when it is missing (None), else a problem."""
        if value is None:
            return default
        if not isinstance(value, bool):
            self.error(node, f"must be true or false, not {_show(value)}")
            return default
        return value

    def vec(self, node: str, value: Any, n: int, what: str, bound: float = math.inf) -> tuple[float, ...] | None:
        """``value`` as ``n`` finite numbers of magnitude at most ``bound``, else None (and a problem)."""
        ok = isinstance(value, list) and len(value) == n
        ok = ok and all(_number(v) and abs(v) <= bound for v in value)
        if not ok:
            limit = f" of magnitude at most {bound:g}" if math.isfinite(bound) else ""
            self.error(node, f"{what} must be a list of {n} finite numbers{limit}, not {_show(value)}")
            return None
        return tuple(float(v) for v in value)

    def unknown(self, node: str, spec: Mapping[str, Any], allowed: set[str]) -> None:
        """A problem for every key of ``spec`` outside ``allowed``."""
        for k in sorted(set(spec) - allowed):
            self.error(f"{node}.{k}" if node else k, f"unknown key (allowed: {', '.join(sorted(allowed))})")
