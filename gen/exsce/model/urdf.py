"""Read a URDF file into the exsce index (revolute, continuous, prismatic, fixed, floating, planar; trees).

A ``floating`` joint (only from the root link to the base) becomes a free-flyer
(:attr:`JointType.FLOATING`); ``<mimic joint= multiplier= offset=>`` becomes
:attr:`Joint.mimic` (checked in :mod:`exsce.model.floating`). A ``planar`` joint ``J`` (its ``<axis>`` is
the plane's normal n) becomes the x/y/yaw chain of :func:`exsce.model.planar.planar_chain` at the joint's
origin: prismatic ``J_x`` along u, prismatic ``J_y`` along v, revolute ``J_yaw`` about n (u, v, n
right-handed: u is the coordinate axis least aligned with n, made orthogonal to it; for n = z, u = x and
v = y), through massless bodies ``J_x_link`` and ``J_y_link``; coordinates (x, y, θ), not Pinocchio's
(x, y, cos θ, sin θ) with velocities in the child frame (docs/floating-base.md, "Mobile bases").

Kinematics, inertias and limits go into the index; collision (else visual) geometry goes beside it,
into :attr:`UrdfImport.geometry` (:mod:`exsce.model.link_geometry`: meshes resolved through a package
search path), never into the index: a URDF whose mesh files are missing still imports, and its geometry
problems are raised only where geometry is needed (MJCF/SDF export). Names become IRIs
``<namespace><name>`` (percent-encoded) and C identifiers (sanitized).

Frame naming, identical to what :mod:`exsce.model.jsonld_export` writes: the frame of
link ``L`` is ``L-root`` (the body's reference frame); the frame where joint ``J`` sits
on its parent link ``P`` is ``P-J``.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from urllib.parse import quote

import numpy as np

from exsce.errors import ModelError, Problem, Severity
from exsce.inputs import DIRECTORY_MESSAGE, read_text
from exsce.model.geometry import c_identifier, inertia_problem, rpy_to_matrix, snap_angle
from exsce.model.index import (
    Body,
    Frame,
    Inertia,
    Joint,
    JointType,
    Limits,
    Mimic,
    Pose,
    RobotModel,
    Vec3,
    as_mat3,
    as_vec3,
)
from exsce.model.link_geometry import RobotGeometry, read_geometry
from exsce.model.planar import ANGULAR_LIMITS, LINEAR_LIMITS, PlanarChain, planar_chain
from exsce.model.tree import assemble_tree, unique_names
from exsce.model.urdf_spec import check_vocabulary

_TYPES = {
    "revolute": JointType.REVOLUTE,
    "continuous": JointType.REVOLUTE,
    "prismatic": JointType.PRISMATIC,
    "fixed": JointType.FIXED,
    "floating": JointType.FLOATING,
    "planar": JointType.FIXED,  # read as three joints (_planar_joint)
}


def default_namespace(robot_name: str) -> str:
    """Namespace IRI given to an imported robot that has none."""
    return f"urn:exsce:robot:{quote(robot_name, safe='')}:"


def body_iri(ns: str, link: str) -> str:
    """IRI of the body of URDF link ``link``."""
    return ns + quote(link, safe="")


def link_frame_iri(ns: str, link: str) -> str:
    """IRI of the reference frame of URDF link ``link``."""
    return ns + quote(f"{link}-root", safe="")


def joint_frame_iri(ns: str, parent_link: str, joint: str) -> str:
    """IRI of the frame where ``joint`` sits on its parent link."""
    return ns + quote(f"{parent_link}-{joint}", safe="")


def joint_iri(ns: str, joint: str) -> str:
    """IRI of URDF joint ``joint``."""
    return ns + quote(joint, safe="")


@dataclass
class UrdfImport:
    """The index read from a URDF, with the IRIs the JSON-LD export must reuse."""

    model: RobotModel
    namespace: str
    label: str
    iris: dict[str, str] = field(default_factory=dict)  # index name -> IRI
    warnings: list[Problem] = field(default_factory=list)
    geometry: RobotGeometry | None = None  # the links' shapes, by body name (not part of the index)


class _Reader:
    def __init__(self, path: str, snap: float | None, allow_nonphysical: bool = False) -> None:
        self.path = path
        self.snap = snap
        self.allow_nonphysical = allow_nonphysical
        self.problems: list[Problem] = []
        self.warnings: list[Problem] = []
        self.with_inertial: set[str] = set()  # links that have an <inertial> element
        self.massless_tensor: list[str] = []  # links of mass 0 with a non-zero rotational inertia

    def warn(self, node: str, message: str) -> None:
        self.warnings.append(Problem(self.path, node, message, Severity.WARNING))

    def error(self, node: str, message: str) -> None:
        self.problems.append(Problem(self.path, node, message))

    def numbers(self, node: str, element: ET.Element | None, attr: str, count: int, default: str) -> np.ndarray:
        text = default if element is None else element.get(attr, default)
        parts = text.split()
        try:
            values = [float(p) for p in parts]
        except ValueError:
            self.error(node, f"'{attr}=\"{text}\"' must be {count} numbers")
            return np.zeros(count)
        if len(values) != count or not all(math.isfinite(v) for v in values):
            self.error(node, f"'{attr}=\"{text}\"' must be {count} finite numbers")
            return np.zeros(count)
        return np.array(values)

    def scalar(self, node: str, element: ET.Element | None, attr: str) -> float | None:
        if element is None or element.get(attr) is None:
            return None
        text = element.get(attr, "")
        try:
            value = float(text)
        except ValueError:
            self.error(node, f"'{attr}=\"{text}\"' is not a number")
            return None
        if not math.isfinite(value):
            self.error(node, f"'{attr}=\"{text}\"' is not finite")
            return None
        return value + 0.0  # -0.0 read as 0.0, as the JSON-LD export writes it

    def origin(self, node: str, element: ET.Element | None) -> Pose:
        origin = None if element is None else element.find("origin")
        xyz = self.numbers(node, origin, "xyz", 3, "0 0 0")
        rpy = self.numbers(node, origin, "rpy", 3, "0 0 0")
        if self.snap is not None:
            rpy = np.array([snap_angle(a, self.snap) for a in rpy])
        return Pose(as_mat3(rpy_to_matrix(*rpy)), as_vec3(xyz))


def read_urdf(
    path: Path,
    namespace: str | None = None,
    snap: float | None = None,
    allow_nonphysical_inertia: bool = False,
    package_path: Sequence[Path | str] = (),
) -> UrdfImport:
    """Parse ``path`` into an index.

    ``snap``: when given, origin angles within this many radians of a multiple of π/2
    are replaced by that multiple (URDFs often write 1.5708 for π/2). Off by default,
    so that the import is faithful to the file. ``allow_nonphysical_inertia`` turns
    principal moments that break the triangle inequality into warnings. ``package_path``:
    directories searched for ``package://`` meshes before ``$ROS_PACKAGE_PATH``
    (:mod:`exsce.model.link_geometry`).
    """
    name = str(path)
    try:
        text = read_text(path)
    except FileNotFoundError:
        raise ModelError([Problem(name, "", "no such file")]) from None
    except IsADirectoryError:
        raise ModelError([Problem(name, "", DIRECTORY_MESSAGE)]) from None
    except OSError as exc:
        raise ModelError([Problem(name, "", f"cannot be read: {exc}")]) from None
    return read_urdf_text(text, name, namespace, snap, allow_nonphysical_inertia, package_path)


def read_urdf_text(
    text: str,
    name: str,
    namespace: str | None = None,
    snap: float | None = None,
    allow_nonphysical_inertia: bool = False,
    package_path: Sequence[Path | str] = (),
) -> UrdfImport:
    """Parse URDF ``text`` (``name`` is used in messages); see :func:`read_urdf`."""
    try:
        root_el = ET.fromstring(text)
    except ET.ParseError as exc:
        hint = "; it looks like a JSON-LD file: give it without --urdf" if text.lstrip()[:1] in ("{", "[") else ""
        raise ModelError([Problem(name, "", f"is not valid XML: {exc}{hint}")]) from None
    if root_el.tag != "robot":
        raise ModelError([Problem(name, "", f"the root element is <{root_el.tag}>, not <robot>: not a URDF")])
    r = _Reader(name, snap, allow_nonphysical_inertia)
    check_vocabulary(root_el, lambda node, message: r.warnings.append(Problem(name, node, message, Severity.WARNING)))
    try:
        return _read_robot(r, root_el, name, namespace, package_path)
    except ModelError as exc:
        # a typo often causes the error (a misspelt <joint> leaves two roots): show both
        raise ModelError(exc.problems + r.warnings) from None


def _read_robot(
    r: _Reader, root_el: ET.Element, name: str, namespace: str | None, package_path: Sequence[Path | str]
) -> UrdfImport:
    label = root_el.get("name") or Path(name).stem
    ns = namespace or default_namespace(label)

    links: dict[str, ET.Element] = {}
    for el in root_el.findall("link"):
        link = el.get("name")
        if not link:
            r.error("<link>", "a link has no name")
            continue
        if link in links:
            r.error(f"link '{link}'", "two links have this name")
        links[link] = el
    joints: dict[str, ET.Element] = {}
    for el in root_el.findall("joint"):
        joint = el.get("name")
        if not joint:
            r.error("<joint>", "a joint has no name")
            continue
        if joint in joints:
            r.error(f"joint '{joint}'", "two joints have this name")
        joints[joint] = el
    if not links:
        r.error("<robot>", "the robot has no links")
    if r.problems:
        raise ModelError(r.problems)

    body_names = unique_names(body_iri(ns, link) for link in links)
    frame_iris = [link_frame_iri(ns, link) for link in links]
    for joint, el in joints.items():
        parent_el = el.find("parent")
        parent = parent_el.get("link", "") if parent_el is not None else ""
        frame_iris.append(joint_frame_iri(ns, parent, joint))
    frame_names = unique_names(frame_iris)
    joint_names = unique_names(joint_iri(ns, j) for j in joints)
    iris = {v: k for k, v in {**body_names, **frame_names, **joint_names}.items()}
    by_body_name = {body_names[body_iri(ns, link)]: link for link in links}

    bodies = [_read_body(r, link, el, ns, body_names, frame_names) for link, el in links.items()]
    frames = [
        Frame(frame_names[link_frame_iri(ns, link)], link_frame_iri(ns, link), body_names[body_iri(ns, link)])
        for link in links
    ]
    index_joints: list[Joint] = []
    used = {*body_names.values(), *frame_names.values(), *joint_names.values()}
    chain_joint: dict[str, str] = {}  # index joint of a planar chain -> its URDF joint
    for joint, el in joints.items():
        j = _read_joint(r, joint, el, ns, links, body_names, frame_names, joint_names)
        if j is not None and el.get("type") == "planar":
            chain = _planar_joint(r, joint, el, j, ns, used)
            bodies += chain.bodies
            frames += chain.frames
            index_joints += chain.joints
            used |= {b.name for b in chain.bodies} | {x.name for x in chain.joints} | {f.name for f in chain.frames}
            chain_joint.update({x.name: joint for x in chain.joints})
            chain_joint.update({b.name: joint for b in chain.bodies})
        elif j is not None:
            index_joints.append(j)
            frames.append(
                Frame(j.parent_frame, joint_frame_iri(ns, by_body_name[j.parent], joint), j.parent, j.placement)
            )
    if r.problems:
        raise ModelError(r.problems)

    def where(item: str) -> tuple[str, str]:
        if item in by_body_name:
            return name, f"link '{by_body_name[item]}'"
        if item in chain_joint:
            return name, f"joint '{chain_joint[item]}'"
        for joint in joints:
            if joint_names[joint_iri(ns, joint)] == item:
                return name, f"joint '{joint}'"
        return name, item

    model = assemble_tree(label_to_model_name(label), bodies, index_joints, frames, where, sources=(name,))
    urdf_joint = {joint_names[joint_iri(ns, j)]: j for j in joints} | chain_joint
    _check_masses(r, model, by_body_name, urdf_joint)
    if r.problems:
        raise ModelError(r.problems)
    geometry = read_geometry(name, links, {link: body_names[body_iri(ns, link)] for link in links}, package_path)
    return UrdfImport(model, ns, label, iris, r.warnings, geometry)


def _check_masses(r: _Reader, model: RobotModel, link_of: dict[str, str], urdf_joint: dict[str, str]) -> None:
    """Massless moving links (a missing or misspelt <inertial>) and mass-0 links with a rotational inertia.

    A link of mass 0 with a rotational inertia is accepted (the inertia ignored, with a
    warning) when it never moves, being the root or fixed to it: it cannot affect any
    output. When it moves it is an error (no rigid body has a rotational inertia without
    mass, and the inertia would matter), unless non-physical inertias are allowed: then
    the inertia is ignored with a warning.
    """
    fixed = model.fixed_to_root()
    for link in r.massless_tensor:
        body = next(b for b, lk in link_of.items() if lk == link)
        node = f"link '{link}'"
        if body in fixed:
            r.warn(node, "mass 0 with a rotational inertia: the inertia is ignored (this link never moves)")
        else:
            joint = _moving_joint(model, body)
            message = (
                f"a body of mass 0 cannot have a rotational inertia, and this one moves with joint "
                f"'{urdf_joint.get(joint, joint)}'"
            )
            if r.allow_nonphysical:
                r.warn(node, message + "; the inertia is ignored (the link is massless)")
            else:
                r.error(node, message + ": give its mass (--allow-nonphysical-inertia ignores the inertia)")
    for moving in model.movable_joints():
        if moving.child not in link_of:
            continue  # a massless body of a planar joint's chain
        group = _welded_group(model, moving.child)
        if not any(link_of.get(b) in r.with_inertial for b in group):
            welded = " (nor have the links fixed to it)" if len(group) > 1 else ""
            r.warn(
                f"link '{link_of[moving.child]}'",
                f"moved by joint '{urdf_joint[moving.name]}' but has no <inertial>{welded}: it is massless",
            )


def _welded_group(model: RobotModel, body: str) -> list[str]:
    """``body`` and the bodies fixed to it further out (they move as one rigid body)."""
    group = [body]
    for j in model.joints:
        if j.type is JointType.FIXED and j.parent in group:
            group.append(j.child)
    return group


def _moving_joint(model: RobotModel, body: str) -> str:
    """The nearest movable joint between ``body`` and the root."""
    parent_joint = {j.child: j for j in model.joints}
    j = parent_joint[body]
    while not j.dof:
        j = parent_joint[j.parent]
    return j.name


def label_to_model_name(label: str) -> str:
    """The model name (a C identifier) for a robot label such as 'GEN3-7DOF_V12'."""
    return c_identifier(label)


def _read_body(
    r: _Reader, link: str, el: ET.Element, ns: str, body_names: dict[str, str], frame_names: dict[str, str]
) -> Body:
    node = f"link '{link}'"
    inertia = None
    inertial = el.find("inertial")
    if inertial is not None:
        r.with_inertial.add(link)
        mass = r.scalar(node, inertial.find("mass"), "value")
        tensor_el = inertial.find("inertia")
        comps = {k: r.scalar(node, tensor_el, k) or 0.0 for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        local = np.array(
            [
                [comps["ixx"], comps["ixy"], comps["ixz"]],
                [comps["ixy"], comps["iyy"], comps["iyz"]],
                [comps["ixz"], comps["iyz"], comps["izz"]],
            ]
        )
        origin = r.origin(node, inertial)
        rot = np.asarray(origin.rotation)
        with np.errstate(over="ignore", invalid="ignore"):
            tensor = local if origin.rotation == Pose().rotation else rot @ local @ rot.T
            tensor = 0.5 * (tensor + tensor.T)  # exactly symmetric despite rounding
        if mass is None:
            problem: tuple[str, bool] | None = ("<inertial> has no <mass value=...>", False)
        elif not np.all(np.isfinite(tensor)):
            problem = ("<inertia>: its components are too large: they overflow a float", False)
        else:
            problem = inertia_problem(mass, tensor)
        if mass == 0.0 and np.any(tensor):
            r.massless_tensor.append(link)  # decided once the tree is known (_check_masses)
        elif problem and not (problem[1] and r.allow_nonphysical):
            r.error(node, problem[0] + (" (--allow-nonphysical-inertia accepts it)" if problem[1] else ""))
        elif mass:
            if problem:
                r.warnings.append(Problem(r.path, node, problem[0] + "; accepted", Severity.WARNING))
            inertia = Inertia(mass, origin.translation, as_mat3(tensor))
    iri = body_iri(ns, link)
    return Body(body_names[iri], iri, frame_names[link_frame_iri(ns, link)], inertia)


def _read_joint(
    r: _Reader,
    joint: str,
    el: ET.Element,
    ns: str,
    links: dict[str, ET.Element],
    body_names: dict[str, str],
    frame_names: dict[str, str],
    joint_names: dict[str, str],
) -> Joint | None:
    node = f"joint '{joint}'"
    kind = el.get("type", "")
    if kind not in _TYPES:
        supported = ", ".join(sorted(_TYPES))
        r.error(node, f"joint type '{kind}' is not supported (supported: {supported})")
        return None
    ends = []
    for tag in ("parent", "child"):
        end_el = el.find(tag)
        link = end_el.get("link") if end_el is not None else None
        if not link:
            r.error(node, f"has no <{tag} link=...>")
            return None
        if link not in links:
            r.error(node, f"its {tag} link '{link}' is not defined")
            return None
        ends.append(link)
    parent, child = ends
    if parent == child:
        r.error(node, f"connects link '{parent}' to itself")
        return None
    jtype = _TYPES[kind]
    axis = (1.0, 0.0, 0.0)
    if jtype is JointType.FLOATING:
        if el.find("limit") is not None:
            r.error(node, "a floating joint cannot have <limit>")
        if el.find("mimic") is not None:
            r.error(node, "a floating joint cannot have <mimic>")
        if el.find("axis") is not None:
            r.warn(node, "the <axis> of a floating joint means nothing: ignored")
        axis = (0.0, 0.0, 1.0)
    elif jtype is not JointType.FIXED:
        raw = r.numbers(node, el.find("axis"), "xyz", 3, "1 0 0")
        norm = _length(raw)
        if norm < 1e-9:
            r.error(node, "its axis is the zero vector")
            return None
        if abs(norm - 1.0) > 1e-6:
            r.warnings.append(Problem(r.path, node, f"axis length {norm:g} normalized to 1", Severity.WARNING))
        axis = as_vec3(_unit(raw, norm)) if norm != 1.0 else as_vec3(raw)
    moving = jtype in (JointType.REVOLUTE, JointType.PRISMATIC)
    limit_el = el.find("limit")
    limits = Limits(
        lower=r.scalar(node, limit_el, "lower") if kind in ("revolute", "prismatic") else None,
        upper=r.scalar(node, limit_el, "upper") if kind in ("revolute", "prismatic") else None,
        velocity=r.scalar(node, limit_el, "velocity") if moving else None,
        effort=r.scalar(node, limit_el, "effort") if moving else None,
    )
    _check_rates(r, node, limits.velocity, limits.effort)
    if limits.lower is not None and limits.upper is not None and limits.lower > limits.upper:
        r.warn(
            node,
            f'<limit lower="{limits.lower:g}" upper="{limits.upper:g}">: lower exceeds upper, read as no '
            "position limits (a common way to write 'unlimited')",
        )
        limits = Limits(None, None, limits.velocity, limits.effort)
    mimic = None
    if jtype is JointType.FIXED and el.find("mimic") is not None and kind != "planar":
        r.warn(node, "<mimic> on a fixed joint is ignored (a fixed joint does not move)")
    elif jtype is not JointType.FLOATING:
        mimic = _read_mimic(r, node, el.find("mimic"), joint_names, ns)
    if jtype is JointType.FIXED:
        axis = (0.0, 0.0, 1.0)
    return Joint(
        name=joint_names[joint_iri(ns, joint)],
        iri=joint_iri(ns, joint),
        type=jtype,
        parent=body_names[body_iri(ns, parent)],
        child=body_names[body_iri(ns, child)],
        parent_frame=frame_names[joint_frame_iri(ns, parent, joint)],
        child_frame=frame_names[link_frame_iri(ns, child)],
        placement=r.origin(node, el),
        axis=axis,
        limits=limits,
        mimic=mimic,
    )


def _length(v: np.ndarray) -> float:
    """The Euclidean length of ``v`` (inf when it exceeds the largest float, never a spurious overflow warning)."""
    with np.errstate(over="ignore"):
        return float(np.linalg.norm(v))


def _unit(v: np.ndarray, norm: float) -> np.ndarray:
    """``v / norm`` (``norm`` its length); scaled first when the length overflowed, so that a huge axis
    such as ``1e200 1e200 0`` gives its direction, not the zero vector."""
    if math.isfinite(norm):
        return v / norm
    scaled = v / float(np.max(np.abs(v)))
    return scaled / float(np.linalg.norm(scaled))


def _check_rates(r: _Reader, node: str, velocity: float | None, effort: float | None) -> None:
    """A velocity or effort limit is a magnitude: negative is an error (the JSON-LD graph refuses it too)."""
    for key, value in (("velocity", velocity), ("effort", effort)):
        if value is not None and value < 0:
            r.error(node, f'<limit {key}="{value:g}">: the maximum {key} must not be negative')


def _plane_axes(n: np.ndarray) -> tuple[Vec3, Vec3, Vec3]:
    """(u, v, n): u the coordinate axis least aligned with the unit normal ``n``, made orthogonal to it;
    v = n × u (so u × v = n)."""
    k = int(np.argmin(np.abs(n)))
    e = np.eye(3)[k]
    u = e - float(e @ n) * n
    u = u / np.linalg.norm(u)
    v = np.cross(n, u)
    return as_vec3(u), as_vec3(v), as_vec3(n)


def _planar_joint(r: _Reader, joint: str, el: ET.Element, j: Joint, ns: str, used: set[str]) -> PlanarChain:
    """The x/y/yaw chain of URDF planar joint ``joint`` (``j``: it read as one joint, ``axis`` its normal)."""
    node = f"joint '{joint}'"
    raw = r.numbers(node, el.find("axis"), "xyz", 3, "0 0 1")
    norm = _length(raw)
    if norm < 1e-9:
        r.error(node, "its axis (the plane's normal) is the zero vector")
        norm, raw = 1.0, np.array([0.0, 0.0, 1.0])
    if el.find("mimic") is not None:
        r.error(node, "a planar joint cannot have <mimic>")
    limit_el = el.find("limit")
    velocity = r.scalar(node, limit_el, "velocity")
    effort = r.scalar(node, limit_el, "effort")
    _check_rates(r, node, velocity, effort)
    if limit_el is not None and (limit_el.get("lower") is not None or limit_el.get("upper") is not None):
        r.warn(node, "the lower/upper <limit> of a planar joint is ignored (its plane has no position limits)")
    linear = Limits(
        velocity=LINEAR_LIMITS.velocity if velocity is None else velocity,
        effort=LINEAR_LIMITS.effort if effort is None else effort,
    )
    angular = Limits(
        velocity=ANGULAR_LIMITS.velocity if velocity is None else velocity,
        effort=ANGULAR_LIMITS.effort if effort is None else effort,
    )
    base = j.name
    return planar_chain(
        parent=j.parent,
        parent_frame=j.parent_frame,
        placement=j.placement,
        child=j.child,
        child_frame=j.child_frame,
        names=(f"{base}_x_link", f"{base}_y_link", f"{base}_x", f"{base}_y", f"{base}_yaw"),
        ns=ns,
        axes=_plane_axes(_unit(np.asarray(raw, dtype=float), norm)),
        limits=(linear, linear, angular),
        used=used,
    )


def _read_mimic(r: _Reader, node: str, el: ET.Element | None, joint_names: dict[str, str], ns: str) -> Mimic | None:
    """``<mimic joint= multiplier= offset=>`` (URDF defaults 1 and 0); the master is checked with the tree."""
    if el is None:
        return None
    master = el.get("joint")
    if not master:
        r.error(node, "<mimic> has no joint=...")
        return None
    multiplier = r.scalar(node, el, "multiplier")
    offset = r.scalar(node, el, "offset")
    name = joint_names.get(joint_iri(ns, master))
    if name is None:
        r.error(node, f"<mimic joint=\"{master}\">: the robot has no joint '{master}'")
        return None
    return Mimic(name, 1.0 if multiplier is None else multiplier, 0.0 if offset is None else offset)
