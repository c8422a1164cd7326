"""The one typed model of a floor plan that both syntaxes (v1 ``.floorplan``, v2 ``.fpm``) map onto.

Units: every number is SI (lengths in metres, angles in radians), converted from the unit written in the
source.  A value may instead be a reference to a plan variable (:class:`VarRef`), kept so that a variant
written back keeps its variables.  The plan holds what the author wrote, resolved to names and SI; the
frame convention of every element is fixed by :mod:`exsce.env.geometry`, the plan's only interpreter.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal


@dataclass(frozen=True)
class Where:
    """A source position, rendered ``file:line:column``."""

    file: str = ""
    line: int = 0
    col: int = 0

    def __str__(self) -> str:
        return f"{self.file}:{self.line}:{self.col}" if self.line else self.file


@dataclass(frozen=True)
class VarRef:
    """A reference to a plan variable, optionally negated (``-name``)."""

    name: str
    negate: bool = False


Num = float | VarRef
Kind = Literal["length", "angle"]


@dataclass
class Variable:
    """``metres n = 1 m`` (v1) / ``var n = 1 m`` (v2): a named length or angle (SI value)."""

    name: str
    value: float
    kind: Kind
    where: Where = field(default_factory=Where)


@dataclass
class Rectangle:
    """A rectangle centred on its frame: ``width`` along x, ``length`` along y (``height`` along z for openings)."""

    width: Num
    length: Num


@dataclass
class Circle:
    """A circle centred on its frame (approximated by :data:`exsce.env.geometry.CIRCLE_SEGMENTS` edges)."""

    radius: Num


@dataclass
class Polygon:
    """A polygon given by its points in its frame (closed implicitly, last point to first)."""

    points: list[tuple[Num, Num]]


Shape = Rectangle | Circle | Polygon


@dataclass
class FrameRef:
    """A reference frame: the world (``space is None``), a space's frame, or one of its walls' frames."""

    space: str | None = None
    wall: int | None = None
    where: Where = field(default_factory=Where)

    def label(self) -> str:
        """The frame as written: ``world``, ``room`` or ``room.walls[2]``."""
        if self.space is None:
            return "world"
        return self.space if self.wall is None else f"{self.space}.walls[{self.wall}]"


@dataclass
class Pose:
    """A planar-or-vertical pose: translation (x, y, z) and one rotation angle about the element's axis."""

    x: Num = 0.0
    y: Num = 0.0
    z: Num = 0.0
    angle: Num = 0.0
    has_z: bool = False  # v1: whether ``z`` was written (kept for round-trips)


@dataclass
class Placement:
    """Where a space is: the pose of its ``of_wall`` frame (or its own frame) w.r.t. ``wrt``."""

    wrt: FrameRef
    of_wall: int | None
    pose: Pose
    spaced: bool = False
    not_aligned: bool = False


@dataclass
class Feature:
    """A column or divider: a prism of ``shape`` and ``height`` in a space (or one of its walls') frame."""

    name: str
    kind: Literal["column", "divider"]
    shape: Shape
    height: Num
    wrt_wall: int | None
    pose: Pose
    where: Where = field(default_factory=Where)


@dataclass
class Space:
    """A space (room, corridor): its floor shape, placement, wall values (None = plan default), features."""

    name: str
    shape: Shape
    placement: Placement
    thickness: Num | None = None
    height: Num | None = None
    features: list[Feature] = field(default_factory=list)
    where: Where = field(default_factory=Where)


@dataclass
class WallRef:
    """Wall ``index`` of space ``space``."""

    space: str
    index: int
    where: Where = field(default_factory=Where)

    def label(self) -> str:
        return f"{self.space}.walls[{self.index}]"


@dataclass
class Opening:
    """An entryway or window cut through one wall or two adjacent walls.

    ``pose`` is in the frame of the first wall; ``pose.z`` is the opening's bottom (``anchor == "bottom"``,
    v1) or its centre (``anchor == "centre"``, v2), as written; ``pose.angle`` is a rotation about the
    wall's y axis.
    """

    name: str
    kind: Literal["entryway", "window"]
    walls: list[WallRef]
    width: Num
    height: Num
    pose: Pose
    anchor: Literal["bottom", "centre"] = "bottom"
    where: Where = field(default_factory=Where)


@dataclass
class Plan:
    """A floor plan: named spaces and openings, defaults for wall thickness and height, variables."""

    name: str
    syntax: Literal["v1", "v2"]
    spaces: list[Space]
    openings: list[Opening] = field(default_factory=list)
    variables: dict[str, Variable] = field(default_factory=dict)
    default_thickness: Num | None = None
    default_height: Num | None = None
    file: str = ""
    warnings: list[str] = field(default_factory=list)
    duplicated: set[str] = field(default_factory=set)  # space names repeated in the source (renamed)

    def value(self, num: Num) -> float:
        """The SI value of ``num`` (a number or a variable reference)."""
        if isinstance(num, VarRef):
            v = self.variables[num.name].value
            return -v if num.negate else v
        return float(num)

    def space(self, name: str) -> Space | None:
        """The space called ``name``, if any."""
        return next((s for s in self.spaces if s.name == name), None)
