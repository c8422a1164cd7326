"""A robot's geometry beside its :class:`~exsce.model.index.RobotModel`: URDF shapes per body, meshes found.

Kept out of the index on purpose: the solvers never see it, the JSON-LD round trip does not carry it and
the tree index is the same with or without it. Per link, the ``<collision>`` elements are read, or the
``<visual>`` ones when the link has no collision element: ``box`` (``size``), ``cylinder`` and ``capsule``
(``radius``, ``length`` along z), ``sphere`` (``radius``) and ``mesh`` (``filename``, ``scale``: three
numbers or one), each at its ``<origin>`` in the link frame (= the body's reference frame).

Mesh file names: a plain path (relative to the URDF's folder), ``file://`` (absolute, percent-decoded) and
``package://<pkg>/<path>``, resolved through the package search path: the directories given
(``package_path``: ``exsce-gen --package-path DIR``, a world file's ``robot.package_path``), then those of
``ROS_PACKAGE_PATH`` (colon-separated). In each directory ``D``, ``<pkg>`` is ``D/<pkg>``, else ``D`` itself
when its ``package.xml`` names ``<pkg>``, else the first sub-directory of ``D`` (by name) whose
``package.xml`` names it.

Nothing here is an import error: a URDF whose meshes are missing or whose geometry is malformed imports as
before (the solvers do not need it). The problems are kept in :attr:`RobotGeometry.problems` and raised by
:meth:`RobotGeometry.require` where geometry is needed (the MJCF and SDF exports), each naming the URDF, the
link and the path.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import unquote, urlsplit

import numpy as np

from exsce.errors import ModelError, Problem
from exsce.model.geometry import rpy_to_matrix

#: The environment variable of ROS's package search path.
ROS_PACKAGE_PATH = "ROS_PACKAGE_PATH"
#: The geometry kinds a :class:`LinkShape` can have.
KINDS = ("box", "cylinder", "capsule", "sphere", "mesh")


@dataclass(frozen=True)
class LinkShape:
    """One shape of a body, in the body's reference frame.

    ``size``: box ``(x, y, z)`` (full lengths), cylinder and capsule ``(radius, length)``, sphere
    ``(radius,)``, mesh ``(sx, sy, sz)`` (the scale). ``role``: ``collision``, or ``visual`` when the link has
    no collision element. ``mesh``: the file a mesh shape names, resolved (``None`` for primitives).
    """

    kind: str
    size: tuple[float, ...]
    pose: np.ndarray  # 4×4
    link: str
    role: str = "collision"
    mesh: MeshFile | None = None


@dataclass(frozen=True)
class MeshFile:
    """A mesh file name as written (``uri``) and the file it names (``path``; ``None`` when not found)."""

    uri: str
    path: Path | None


@dataclass
class RobotGeometry:
    """The shapes of a robot's bodies (by index body name) and the problems met reading them."""

    source: str
    shapes: dict[str, tuple[LinkShape, ...]] = field(default_factory=dict)
    problems: list[Problem] = field(default_factory=list)

    def of(self, body: str) -> tuple[LinkShape, ...]:
        """The shapes of ``body`` (empty when it has none)."""
        return self.shapes.get(body, ())

    def require(self) -> None:
        """Raise :class:`ModelError` listing every problem (missing meshes, malformed geometry), if any."""
        if self.problems:
            raise ModelError(list(self.problems))


def package_search_path(package_path: Sequence[Path | str] = ()) -> tuple[Path, ...]:
    """The directories searched for ``package://`` names: ``package_path``, then ``$ROS_PACKAGE_PATH``."""
    env = os.environ.get(ROS_PACKAGE_PATH, "")
    return tuple(Path(p) for p in package_path) + tuple(Path(p) for p in env.split(":") if p)


def _package_name(folder: Path) -> str | None:
    try:
        root = ET.parse(folder / "package.xml").getroot()
    except (OSError, ET.ParseError):
        return None
    name = root.find("name")
    return (name.text or "").strip() if name is not None else None


def find_package(package: str, search: Sequence[Path]) -> Path | None:
    """The folder of ROS package ``package`` in ``search`` (see the module doc), or ``None``."""
    if not package or package in (".", "..") or "/" in package or "\\" in package:
        return None
    for d in search:
        if (d / package).is_dir():
            return d / package
        if _package_name(d) == package:
            return d
        try:
            children = sorted(p for p in d.iterdir() if p.is_dir())
        except OSError:
            continue
        for child in children:
            if _package_name(child) == package:
                return child
    return None


def resolve_mesh(uri: str, base: Path, search: Sequence[Path]) -> tuple[Path | None, str]:
    """(the file ``uri`` names, ``""``) or (``None``, why not), ``base`` being the URDF's folder."""
    parts = urlsplit(uri)
    scheme = parts.scheme.lower() if len(parts.scheme) > 1 else ""  # "C:" is a drive, not a scheme
    if scheme == "package":
        package, rest = parts.netloc, unquote(parts.path).lstrip("/")
        folder = find_package(package, search)
        if folder is None:
            where = (
                ", ".join(str(d) for d in search)
                or "nothing: give --package-path (a world file: robot.package_path) or set ROS_PACKAGE_PATH"
            )
            return None, f"package '{package}' not found (searched {where})"
        path = folder / rest
    elif scheme == "file":
        path = Path(unquote(parts.path))
    elif scheme:
        return None, f"the scheme '{scheme}://' is not supported (a path, file:// or package://)"
    else:
        path = base / uri
    if not path.is_file():
        return None, f"no such file {path}"
    return path, ""


class _Parser:
    """Reads the geometry elements of one URDF, collecting problems instead of raising."""

    def __init__(self, source: str, base: Path, search: Sequence[Path]) -> None:
        self.geometry = RobotGeometry(source)
        self.base = base
        self.search = tuple(search)

    def problem(self, link: str, message: str) -> None:
        self.geometry.problems.append(Problem(self.geometry.source, f"link '{link}'", message))

    def numbers(
        self, link: str, el: ET.Element, attr: str, counts: tuple[int, ...], default: str | None
    ) -> list[float]:
        text = el.get(attr, default)
        if text is None:
            self.problem(link, f"<{el.tag}> has no {attr}=...")
            return []
        try:
            values = [float(v) for v in text.split()]
        except ValueError:
            values = []
        if len(values) not in counts or not all(math.isfinite(v) for v in values):
            self.problem(link, f'<{el.tag} {attr}="{text}"> must be {" or ".join(map(str, counts))} finite numbers')
            return []
        return values

    def pose(self, link: str, el: ET.Element) -> np.ndarray:
        m = np.eye(4)
        origin = el.find("origin")
        if origin is not None:
            xyz = self.numbers(link, origin, "xyz", (3,), "0 0 0") or [0.0] * 3
            rpy = self.numbers(link, origin, "rpy", (3,), "0 0 0") or [0.0] * 3
            m[:3, :3] = rpy_to_matrix(*rpy)
            m[:3, 3] = xyz
        return m

    def shape(self, link: str, el: ET.Element, role: str) -> LinkShape | None:
        geom = el.find("geometry")
        kinds = [] if geom is None else [g for g in geom if g.tag in KINDS]
        if not kinds:
            self.problem(link, f"<{role}> has no <geometry> with a box, cylinder, capsule, sphere or mesh")
            return None
        g, pose = kinds[0], self.pose(link, el)
        positive = {"box": ("size", (3,)), "sphere": ("radius", (1,))}
        if g.tag == "mesh":
            return self.mesh(link, g, pose, role)
        if g.tag in ("cylinder", "capsule"):
            size = self.numbers(link, g, "radius", (1,), None) + self.numbers(link, g, "length", (1,), None)
            ok = len(size) == 2
        else:
            attr, counts = positive[g.tag]
            size = self.numbers(link, g, attr, counts, None)
            ok = bool(size)
        if ok and not all(v > 0 for v in size):
            self.problem(link, f"<{g.tag}> sizes must be positive, not {' '.join(f'{v:g}' for v in size)}")
            return None
        return LinkShape(g.tag, tuple(size), pose, link, role) if ok else None

    def mesh(self, link: str, g: ET.Element, pose: np.ndarray, role: str) -> LinkShape | None:
        uri = g.get("filename", "")
        if not uri:
            self.problem(link, "<mesh> has no filename=...")
            return None
        scale = self.numbers(link, g, "scale", (1, 3), "1 1 1")
        if not scale:
            return None
        if len(scale) == 1:
            scale *= 3
        if any(v == 0 for v in scale):
            self.problem(link, f"mesh '{uri}': a scale of 0 flattens it")
            return None
        path, why = resolve_mesh(uri, self.base, self.search)
        if path is None:
            self.problem(link, f"mesh '{uri}' not found: {why}")
        return LinkShape("mesh", tuple(scale), pose, link, role, MeshFile(uri, path))

    def link(self, link: str, el: ET.Element) -> tuple[LinkShape, ...]:
        collision = el.findall("collision")
        role, elements = ("collision", collision) if collision else ("visual", el.findall("visual"))
        return tuple(s for e in elements if (s := self.shape(link, e, role)) is not None)


def read_geometry(
    source: str, links: dict[str, ET.Element], body_of: dict[str, str], package_path: Sequence[Path | str] = ()
) -> RobotGeometry:
    """The geometry of a URDF's links (``links``: name -> ``<link>``; ``body_of``: link -> body name)."""
    parser = _Parser(source, Path(source).parent, package_search_path(package_path))
    for link, el in links.items():
        shapes = parser.link(link, el)
        if shapes:
            parser.geometry.shapes[body_of[link]] = shapes
    return parser.geometry
