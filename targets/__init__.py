"""C sources of exsce's robot-interface targets, shipped as package data (``exsce.targets``).

Each folder holds one target; :func:`target_files` lists what a generated project copies.
"""

from __future__ import annotations

from importlib import resources
from importlib.resources.abc import Traversable


def target_files(name: str) -> dict[str, str]:
    """Relative path -> text of every C/CMake source of target ``name``."""
    root = resources.files(__name__).joinpath(name)
    files: dict[str, str] = {}

    def walk(node: Traversable, prefix: str) -> None:
        for child in sorted(node.iterdir(), key=lambda c: c.name):
            if child.is_dir():
                walk(child, f"{prefix}{child.name}/")
            elif child.name.endswith((".c", ".h", ".txt", ".md")):
                files[prefix + child.name] = child.read_text(encoding="utf-8")

    walk(root, "")
    return files
