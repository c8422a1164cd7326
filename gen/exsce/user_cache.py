"""The user's cache folder for exsce's builds: ``$XDG_CACHE_HOME/exsce``, else ``~/.cache/exsce``."""

from __future__ import annotations

import os
from pathlib import Path


def user_cache_dir(kind: str) -> Path:
    """``$XDG_CACHE_HOME/exsce/<kind>``, else ``~/.cache/exsce/<kind>`` (an empty ``XDG_CACHE_HOME`` counts as
    unset, as the XDG base directory specification says); ``kind`` names the cache (``bindings``, ``run``)."""
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(base) / "exsce" / kind
