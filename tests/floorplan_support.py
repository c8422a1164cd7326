"""Floor plans for tests: one rectangular room centred on the world origin."""

from __future__ import annotations


def one_room(name: str, width: float, length: float, thickness_mm: int = 200, height: float = 2.5) -> str:
    """A v1 floor plan ``name``: one space ``r``, ``width`` × ``length`` m inside its walls, centred on the origin."""
    return f"""Floor plan: {name}
    Space r:
        shape: Rectangle width={width} m, length={length} m
        location:
            from: world
            to: this
            pose:
                translation: x: 0.0 m, y: 0.0 m
                rotation: 0.0 deg
    Default values:
        Wall thickness: {thickness_mm} mm
        Wall height: {height} m
"""
