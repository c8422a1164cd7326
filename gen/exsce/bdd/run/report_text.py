"""Text of a report field made safe for the HTML and JUnit reports.

Every character is shown as it is, except those that are not text in HTML or XML 1.0: C0
controls other than tab and newline (carriage return included: parsers fold it into a newline),
DEL, C1 controls, lone surrogates and U+FFFE/U+FFFF. Those are written as their Python escape
(``\\x01``, ``\\r``, ``\\ud800``), so a hostile name stays visible and the file stays parseable.
"""

from __future__ import annotations

import html
import re

_NOT_TEXT = re.compile("[\x00-\x08\x0b-\x1f\x7f-\x9f\ud800-\udfff\ufffe\uffff]")


def printable(text: str) -> str:
    """``text`` with every character that is not HTML/XML text replaced by its Python escape."""
    return _NOT_TEXT.sub(lambda m: repr(m.group(0))[1:-1], text)


def escape(text: str) -> str:
    """``text`` made :func:`printable`, then HTML-escaped (quotes included)."""
    return html.escape(printable(text), quote=True)
