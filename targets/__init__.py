"""exsce's robot-interface targets, shipped as package data (``exsce.targets``).

Each folder is one target and its only home: its ``README.md``, its C sources (copied
into generated projects, :func:`target_files`) and/or its Jinja2 templates (``*.j2``,
rendered by :mod:`exsce.codegen` as ``<target>/<file>.j2``, never copied). Adding a
target is adding a folder (plus the generator code that renders it).
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable

#: Files of a target folder copied verbatim into a generated project (templates are not).
SHIPPED_SUFFIXES = (".c", ".h", ".txt", ".md")


def target_names() -> list[str]:
    """The targets: the folders of this package that have a README.md (sorted)."""
    root = resources.files(__name__)
    return sorted(c.name for c in root.iterdir() if c.is_dir() and c.joinpath("README.md").is_file())


def target_files(name: str) -> dict[str, str]:
    """Relative path -> text of every C/CMake source (and README) of target ``name``; no templates."""
    root = resources.files(__name__).joinpath(name)
    files: dict[str, str] = {}

    def walk(node: Traversable, prefix: str) -> None:
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            if child.is_dir():
                if child.name != "__pycache__":
                    walk(child, f"{prefix}{child.name}/")
            elif child.name.endswith(SHIPPED_SUFFIXES):
                files[prefix + child.name] = child.read_text(encoding="utf-8")

    walk(root, "")
    return files
