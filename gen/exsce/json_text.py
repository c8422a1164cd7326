"""``json.dumps(obj, indent=1)`` byte for byte, several times faster.

With an indent, :mod:`json` falls back from its C encoder to a generator-based Python one;
the IR and algorithm JSON-LD files of a generated project are large enough for that to
show in the start-up time of ``exsce-gen``. :func:`dumps_indent1` writes the same text
(``ensure_ascii``, separators ``,`` and ``: ``, keys in insertion order) by plain
recursion over the containers, with the C string encoder for strings. Unlike
:func:`json.dumps` it does not detect circular references (a cycle exhausts the recursion
limit instead); exsce's documents are trees.
"""

from __future__ import annotations

from json.encoder import INFINITY
from json.encoder import encode_basestring_ascii as _string
from typing import Any

_float_repr = float.__repr__
_int_repr = int.__repr__


def _special_float(o: float, allow_nan: bool) -> str:
    """``NaN``/``Infinity``/``-Infinity`` as :mod:`json` writes them (or its error)."""
    if o != o:
        text = "NaN"
    elif o == INFINITY:
        text = "Infinity"
    else:
        text = "-Infinity"
    if not allow_nan:
        raise ValueError("Out of range float values are not JSON compliant: " + repr(o))
    return text


def _float(o: float, allow_nan: bool) -> str:
    if o != o or o == INFINITY or o == -INFINITY:
        return _special_float(o, allow_nan)
    return _float_repr(o)


def _key(k: Any, allow_nan: bool) -> str:
    if isinstance(k, str):
        return _string(k)
    if isinstance(k, float):
        return _string(_float(k, allow_nan))
    if k is True:
        return '"true"'
    if k is False:
        return '"false"'
    if k is None:
        return '"null"'
    if isinstance(k, int):
        return _string(_int_repr(k))
    raise TypeError(f"keys must be str, int, float, bool or None, not {k.__class__.__name__}")


def _value(o: Any, newline: str, allow_nan: bool) -> str:
    """``o`` as JSON text; ``newline`` is ``"\\n"`` plus the indent of the line ``o`` starts on."""
    t = type(o)
    if t is str:
        return _string(o)
    if t is float:
        if o != o or o == INFINITY or o == -INFINITY:
            return _special_float(o, allow_nan)
        return _float_repr(o)
    if t is int:
        return _int_repr(o)
    if t is dict:
        if not o:
            return "{}"
        inner = newline + " "
        items = []
        for k, v in o.items():
            key = _string(k) if type(k) is str else _key(k, allow_nan)
            if type(v) is str:
                items.append(key + ": " + _string(v))
            elif v is None:
                items.append(key + ": null")
            else:
                items.append(key + ": " + _value(v, inner, allow_nan))
        return "{" + inner + ("," + inner).join(items) + newline + "}"
    if t is list or t is tuple:
        if not o:
            return "[]"
        inner = newline + " "
        sep = "," + inner
        first = type(o[0])
        if first is float or first is str:
            # all floats (or all strings): one C-level map; a TypeError or a NaN/inf ("nan", "inf")
            # sends the list the general way
            try:
                text = sep.join(map(_float_repr if first is float else _string, o))
            except TypeError:
                pass
            else:
                if first is str or "n" not in text:
                    return "[" + inner + text + newline + "]"
        return "[" + inner + sep.join([_value(v, inner, allow_nan) for v in o]) + newline + "]"
    return _other(o, newline, allow_nan)


def _other(o: Any, newline: str, allow_nan: bool) -> str:
    """Constants and subclasses, in the order :mod:`json` tests them."""
    if isinstance(o, str):
        return _string(o)
    if o is None:
        return "null"
    if o is True:
        return "true"
    if o is False:
        return "false"
    if isinstance(o, int):
        return _int_repr(o)
    if isinstance(o, float):
        return _float(o, allow_nan)
    if isinstance(o, (list, tuple)):
        return _value(list(o), newline, allow_nan)
    if isinstance(o, dict):
        return _value(dict(o), newline, allow_nan)
    raise TypeError(f"Object of type {o.__class__.__name__} is not JSON serializable")


def dumps_indent1(obj: Any, allow_nan: bool = True) -> str:
    """``json.dumps(obj, indent=1, ensure_ascii=True, allow_nan=allow_nan)``, the same text."""
    return _value(obj, "\n", allow_nan)
