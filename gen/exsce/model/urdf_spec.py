"""The URDF vocabulary (elements and attributes of the URDF XML specification) and a typo check.

exsce reads kinematics, inertias and limits; everything else the specification
defines (visual and collision geometry, materials, mimic, calibration, dynamics,
safety controllers) is read past silently, as are ``<transmission>``, ``<gazebo>``,
``<sensor>``, ``<ros2_control>`` and PyBullet's link ``<contact>``, whose content
belongs to other tools, a ``<material>`` in ``<collision>`` and the ``dont_collapse``
attribute of joints (both widespread). Anything else is most likely a typo
(``<axsi>``, ``<limt>``, ``<inertail>``) that would silently change the robot: it is
reported once per file and kind (with the count and the first place), with the
closest known name. Elements and attributes in an XML namespace are extensions and
are ignored, except xacro's: a file that still holds xacro markup has not been expanded.
"""

from __future__ import annotations

import difflib
import xml.etree.ElementTree as ET
from collections.abc import Callable

#: tag -> (attributes, child elements); ``None`` children: content not checked.
SPEC: dict[str, tuple[frozenset[str], frozenset[str] | None]] = {}


def _define(tag: str, attributes: str = "", children: str | None = "") -> None:
    SPEC[tag] = (frozenset(attributes.split()), None if children is None else frozenset(children.split()))


_define("robot", "name version", "link joint material transmission gazebo sensor ros2_control")
_define("link", "name", "inertial visual collision contact")
_define("inertial", "", "origin mass inertia")
_define("origin", "xyz rpy")
_define("mass", "value")
_define("inertia", "ixx ixy ixz iyy iyz izz")
_define("visual", "name", "origin geometry material")
_define("collision", "name", "origin geometry material")
_define("geometry", "", "box cylinder sphere mesh capsule")
_define("box", "size")
_define("cylinder", "radius length")
_define("capsule", "radius length")
_define("sphere", "radius")
_define("mesh", "filename scale")
_define("material", "name", "color texture")
_define("color", "rgba")
_define("texture", "filename")
_define(
    "joint", "name type dont_collapse", "origin parent child axis calibration dynamics limit mimic safety_controller"
)
_define("parent", "link")
_define("child", "link")
_define("axis", "xyz")
_define("calibration", "rising falling reference_position")
_define("dynamics", "damping friction")
_define("limit", "lower upper effort velocity")
_define("mimic", "joint multiplier offset")
_define("safety_controller", "soft_lower_limit soft_upper_limit k_position k_velocity")
_define("transmission", "name type", None)
_define("gazebo", "reference", None)
_define("sensor", "name type update_rate", None)
_define("ros2_control", "name type", None)
_define("contact", "", None)

XACRO_NAMESPACES = ("http://www.ros.org/wiki/xacro", "http://ros.org/wiki/xacro", "http://wiki.ros.org/xacro")

#: ``report(node, message)`` receives each finding.
Report = Callable[[str, str], None]


def _namespace(name: str) -> str | None:
    return name[1:].split("}", 1)[0] if name.startswith("{") else None


def _hint(name: str, known: frozenset[str]) -> str:
    close = difflib.get_close_matches(name, sorted(known), n=1, cutoff=0.6)
    return f" (did you mean '{close[0]}'?)" if close else ""


def _node_of(el: ET.Element, owner: str) -> str:
    name = el.get("name")
    if el.tag in ("link", "joint") and name:
        return f"{el.tag} '{name}'"
    return owner


def check_vocabulary(root: ET.Element, report: Report) -> None:
    """Report elements and attributes that the URDF specification does not define, and xacro markup."""
    found: dict[tuple[str, str], list[str]] = {}  # (kind, place) -> nodes, in file order
    messages: dict[tuple[str, str], str] = {}

    def note(key: tuple[str, str], node: str, message: str) -> None:
        found.setdefault(key, []).append(node)
        messages.setdefault(key, message)

    def visit(el: ET.Element, owner: str, path: str) -> None:
        attributes, children = SPEC[el.tag]
        node = _node_of(el, owner)
        if children is None:
            return  # another tool's element (gazebo, transmission, ...): not checked
        for attr in sorted(el.attrib):
            if _namespace(attr) is None and attr not in attributes:
                hint = _hint(attr, attributes)
                note((f"@{attr}", path), node, f"unknown attribute '{attr}' of <{path}>{hint}: it is ignored")
        for child in el:
            if not isinstance(child.tag, str):
                continue  # comments and processing instructions
            ns = _namespace(child.tag)
            if ns is not None:
                if ns in XACRO_NAMESPACES:
                    local = child.tag.split("}", 1)[1]
                    note(("xacro", ""), node, f"<xacro:{local}> is xacro markup: expand the file with xacro first")
                continue
            if child.tag not in children:
                known = ", ".join(sorted(children))
                hint = _hint(child.tag, children)
                message = f"unknown element <{child.tag}> in <{path}>{hint}: it is ignored (URDF defines here: {known})"
                note((child.tag, path), node, message)
                continue
            visit(child, node, f"{path}/{child.tag}" if path != "robot" else child.tag)

    visit(root, "<robot>", "robot")
    for key, nodes in found.items():
        more = f" ({len(nodes)} times)" if len(nodes) > 1 else ""
        report(nodes[0], messages[key] + more)
