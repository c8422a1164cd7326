"""Text a user gives that the generated C holds verbatim (a default log path: in a comment, a string
literal and a printf format at once), checked so that it cannot close or open a comment, end a string,
splice a line or become a conversion. Names from a model never get here: they are C identifiers
(:func:`exsce.model.geometry.c_identifier`).
"""

from __future__ import annotations

from exsce.errors import UsageError

#: What C would read as something else: a quote or backslash (the string's end, an escape), ``%`` (a
#: printf conversion), a comment's end or start, ``??`` (trigraphs: ``??/`` is a backslash in C99).
UNSAFE = ('"', "\\", "%", "*/", "/*", "??")


def verbatim(text: str, what: str) -> str:
    """``text`` if C can hold it verbatim in a comment, a string literal and a printf format, else UsageError."""
    bad = [repr(s) for s in UNSAFE if s in text]
    if not text.isprintable():
        bad.append("a control character")
    if not text or bad:
        why = f": the generated C holds it verbatim, so it cannot contain {', '.join(bad)}" if bad else ""
        raise UsageError(f"{what} {text!r}{why}")
    return text
