"""exsce's CMake modules, shipped as package data (``exsce.cmake``).

``exsce-gen cmake-module`` prints the path of ``ExsceGenerate.cmake`` so that projects
outside an exsce checkout can ``include()`` it.
"""

from __future__ import annotations

from importlib import resources
from pathlib import Path


def module_path(name: str = "ExsceGenerate.cmake") -> Path:
    """Path of the shipped CMake module ``name``."""
    return Path(str(resources.files(__name__).joinpath(name)))
