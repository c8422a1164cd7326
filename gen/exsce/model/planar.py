"""Mobile bases as ordinary joints: the closed-world transform :func:`with_planar_base` and the x/y/yaw
chain it shares with the URDF reader's ``planar`` joints (:func:`planar_chain`).

A planar base is three 1-DoF joints in a row: a prismatic joint along x, a prismatic joint along y and a
revolute joint about z, through two massless intermediate bodies. The model stays a fixed-base tree with
three more coordinates ``(x, y, θ)``, so every target, controller and exporter takes it as it takes any
arm (see ``docs/floating-base.md``, "Mobile bases").
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, replace

from exsce.errors import UsageError
from exsce.model.index import Body, Frame, Joint, JointType, Limits, Pose, RobotModel, Vec3
from exsce.model.tree import claim_name

#: The names :func:`with_planar_base` gives the new root, the two intermediate bodies and the three joints
#: (made unique with a ``_2``, ``_3``… suffix when the model already uses one).
WORLD_BODY = "world"
X_LINK, Y_LINK = "base_x_link", "base_y_link"
X_JOINT, Y_JOINT, YAW_JOINT = "base_x", "base_y", "base_yaw"

#: Default limits of the base joints: no position limits; 1 m/s and 1000 N along x and y, 1 rad/s and
#: 1000 N·m about z (bounds for the joint-limit stage and the *moves safely* clause).
LINEAR_LIMITS = Limits(velocity=1.0, effort=1000.0)
ANGULAR_LIMITS = Limits(velocity=1.0, effort=1000.0)


@dataclass(frozen=True)
class PlanarChain:
    """The bodies, joints and frames of an x/y/yaw chain from ``parent`` to ``child`` (tree order)."""

    bodies: tuple[Body, ...]
    joints: tuple[Joint, ...]
    frames: tuple[Frame, ...]


def planar_chain(
    *,
    parent: str,
    parent_frame: str | None,
    placement: Pose,
    child: str,
    child_frame: str,
    names: tuple[str, str, str, str, str],
    ns: str,
    axes: tuple[Vec3, Vec3, Vec3] = ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0)),
    limits: tuple[Limits, Limits, Limits] = (LINEAR_LIMITS, LINEAR_LIMITS, ANGULAR_LIMITS),
    used: Iterable[str] = (),
) -> PlanarChain:
    """Prismatic ``axes[0]``, prismatic ``axes[1]``, revolute ``axes[2]`` from ``parent`` (at
    ``placement`` of its reference frame; the joint frame ``parent_frame`` is created, named
    ``<parent>_<joint>`` when None) to ``child`` (the last joint ends in its reference frame
    ``child_frame``). ``names``: the two intermediate bodies, then the three joints, each made unique
    against ``used`` and each other. The intermediate bodies are massless; their reference frames are
    ``<body>_root``, the other joint frames ``<parent>_<joint>``."""
    taken = set(used)
    x_link, y_link, jx, jy, jz = (claim_name(n, taken) for n in names)
    x_root, y_root = claim_name(f"{x_link}_root", taken), claim_name(f"{y_link}_root", taken)
    fx = parent_frame if parent_frame is not None else claim_name(f"{parent}_{jx}", taken)
    fy, fz = claim_name(f"{x_link}_{jy}", taken), claim_name(f"{y_link}_{jz}", taken)
    bodies = (Body(x_link, ns + x_link, x_root, None, jx), Body(y_link, ns + y_link, y_root, None, jy))

    def joint(name: str, kind: JointType, up: str, down: str, pframe: str, cframe: str, i: int, at: Pose) -> Joint:
        return Joint(name, ns + name, kind, up, down, pframe, cframe, at, axes[i], limits=limits[i])

    joints = (
        joint(jx, JointType.PRISMATIC, parent, x_link, fx, x_root, 0, placement),
        joint(jy, JointType.PRISMATIC, x_link, y_link, fy, y_root, 1, Pose()),
        joint(jz, JointType.REVOLUTE, y_link, child, fz, child_frame, 2, Pose()),
    )
    frames = (
        Frame(fx, f"{ns}{parent}-{jx}", parent, placement),
        Frame(x_root, f"{ns}{x_link}-root", x_link),
        Frame(fy, f"{ns}{x_link}-{jy}", x_link),
        Frame(y_root, f"{ns}{y_link}-root", y_link),
        Frame(fz, f"{ns}{y_link}-{jz}", y_link),
    )
    return PlanarChain(bodies, joints, frames)


def _namespace_of(iri: str) -> str:
    cut = max(iri.rfind("#"), iri.rfind("/"), iri.rfind(":"))
    return iri[: cut + 1] if cut >= 0 else "urn:exsce:"


def with_planar_base(model: RobotModel) -> RobotModel:
    """``model`` on a planar (mobile) base: a massless root body ``world``, joints ``base_x`` (prismatic x),
    ``base_y`` (prismatic y) and ``base_yaw`` (revolute z) through massless bodies ``base_x_link`` and
    ``base_y_link`` to the old root, all in the old root's frame (names made unique if the model uses
    them). Coordinates ``x, y, θ`` come first; limits :data:`LINEAR_LIMITS` / :data:`ANGULAR_LIMITS`.

    The old root becomes the mobile base; the bodies welded to it move with it. Raises
    :class:`UsageError` for a floating model (a planar base and a floating base together)."""
    if model.is_floating:
        joint = next(j for j in model.joints if j.type is JointType.FLOATING)
        where = ", ".join(model.sources) or "<model>"
        raise UsageError(
            f"{where}: joint '{joint.name}': the model has a floating base; a planar base and a floating base "
            "cannot go together (--planar-base with --floating-base)"
        )
    used = {b.name for b in model.bodies} | {j.name for j in model.joints} | {f.name for f in model.frames}
    world = claim_name(WORLD_BODY, used)
    world_frame = claim_name(f"{world}_root", used)
    base = model.body(model.root)
    ns = _namespace_of(base.iri)
    chain = planar_chain(
        parent=world,
        parent_frame=None,
        placement=Pose(),
        child=base.name,
        child_frame=base.reference_frame,
        names=(X_LINK, Y_LINK, X_JOINT, Y_JOINT, YAW_JOINT),
        ns=ns,
        used=used,
    )
    bodies = (
        Body(world, ns + world, world_frame),
        *chain.bodies,
        replace(base, parent_joint=chain.joints[-1].name),
        *model.bodies[1:],
    )
    frames = (Frame(world_frame, f"{ns}{world}-root", world), *chain.frames, *model.frames)
    return RobotModel(model.name, world, bodies, (*chain.joints, *model.joints), frames, model.sources)
