"""Built-in synthesis steps (see :mod:`exsce.synth.framework` for the protocol).

Data block names are derived from model names: ``q_<joint>``, ``X_<child>_<parent>``
(pose of a body wrt its parent body), ``X_<body>_<root>``, ``v_<body>`` (twist),
``a_<body>`` (spatial acceleration), ``I_<body>`` (inertia), ``f_<body>`` (wrench
transmitted to the parent), ``tau_<joint>``; operators are named after the block they
produce. Conventions: :mod:`exsce.synth.operators`.
"""

from __future__ import annotations

from typing import ClassVar

from exsce.ir import Port
from exsce.model.index import Body, Joint, JointType, Pose
from exsce.synth.framework import Step, SynthContext

SNAP = 1e-14


def snap(x: float) -> float:
    """Exact 0 / ±1 for values within 1e-14 of them (rotations built from rounded angles)."""
    x = float(x)
    if abs(x) < SNAP:
        return 0.0
    if abs(abs(x) - 1.0) < SNAP:
        return 1.0 if x > 0 else -1.0
    return x


def pose_value(p: Pose) -> dict:
    return {
        "rotation": [[snap(v) for v in row] for row in p.rotation],
        "position": [snap(v) for v in p.translation],
    }


ZERO_SPATIAL = {"angular": [0.0, 0.0, 0.0], "linear": [0.0, 0.0, 0.0]}


def joint_params(j: Joint) -> dict:
    return {
        "joint": j.name,
        "type": j.type.value,
        "axis": [snap(v) for v in j.axis],
        "offset": [snap(v) for v in j.offset],
    }


def _is_root(ctx: SynthContext, body: Body) -> bool:
    return body.name == ctx.model.root


def mimic_block(ctx: SynthContext, joint: Joint, slot: str, quantity: str, *, offset: bool = False) -> str:
    """Put on the blackboard ``slot`` of the mimic joint ``joint`` from its master's (already there):
    ``multiplier · master`` (``+ offset`` for positions); returns the new block."""
    m = joint.mimic
    assert m is not None  # callers check
    out = ctx.data(f"{slot}_{ctx.ident(joint.name)}", quantity, about=joint.name, represents=joint.iri)
    ctx.op(
        "mimic-coordinate",
        {"from": ctx.board.get(slot, m.joint), "out": out},
        {"multiplier": float(m.multiplier), "offset": float(m.offset) if offset else 0.0},
        name=f"op_{out}",
        comment=f"{joint.name}: mimics {m.joint} ({slot})",
    )
    ctx.board.put(slot, joint.name, out)
    return out


def mimic_group(ctx: SynthContext, joint: Joint) -> tuple[str, tuple[str, ...]] | None:
    """``(master, its mimic joints)`` when ``joint`` is a master or a mimic joint, else ``None``."""
    master = joint.mimic.joint if joint.mimic is not None else joint.name
    followers = tuple(j.name for j in ctx.model.mimic_joints() if j.mimic is not None and j.mimic.joint == master)
    return (master, followers) if followers else None


def coordinate_ready(ctx: SynthContext, joint: Joint, done: str) -> str | None:
    """The coordinate joint whose force ``tau`` an inward step marked ``done`` acts on at ``joint``'s
    edge: the joint itself, or, in a mimic group, its master once the group's force is complete
    (at the group's last edge; ``None`` before and after, and for fixed joints)."""
    if not joint.dof:
        return None
    group = mimic_group(ctx, joint)
    if group is None:
        return joint.name
    master = group[0]
    if ("tau", master) not in ctx.board or (done, master) in ctx.board:
        return None
    ctx.board.put(done, master, master)
    return master


class JointStateStep(Step):
    """Declares the joint-space input ports (``q``, ``qd``, ``qdd``) and their blocks."""

    name = "joint-state"

    def __init__(self, kinds: tuple[str, ...] = ("q", "qd", "qdd")) -> None:
        self.kinds = kinds

    QUANTITY: ClassVar[dict[str, str]] = {"q": "joint-position", "qd": "joint-velocity", "qdd": "joint-acceleration"}

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            names = tuple(j.name for j in ctx.model.movable_joints())
            for k in self.kinds:
                ctx.port(Port(k, "in", (len(names),), self.QUANTITY[k], names))

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if not joint.dof or (self.kinds[0], joint.name) in ctx.board:
            return
        if joint.mimic is not None:  # the master's inputs first (it may come later in the tree order)
            self.edge(ctx, ctx.model.joint(joint.mimic.joint))
            for k in self.kinds:
                mimic_block(ctx, joint, k, self.QUANTITY[k], offset=k == "q")
            return
        i = ctx.coordinate[joint.name]
        for k in self.kinds:
            name = ctx.data(
                f"{k}_{ctx.ident(joint.name)}",
                self.QUANTITY[k],
                about=joint.name,
                represents=joint.iri,
                role="input",
                port={"name": k, "index": [i]},
            )
            ctx.board.put(k, joint.name, name)


class PoseStep(Step):
    """Outward: pose of each body wrt its parent body from the joint placement and q."""

    name = "pose"
    visits = ("edges",)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        child, parent = ctx.ident(joint.child), ctx.ident(joint.parent)
        out = f"X_{child}_{parent}"
        if joint.type is JointType.FIXED:
            x = joint.placement.compose(Pose(translation=joint.offset))
            ctx.constant(
                out,
                "pose",
                pose_value(x),
                about=joint.name,
                represents=joint.iri,
                comment=f"fixed joint {joint.name}: pose of {joint.child} wrt {joint.parent}",
            )
        else:
            placement = ctx.constant(
                f"X_{ctx.ident(joint.name)}_origin",
                "pose",
                pose_value(joint.placement),
                about=joint.name,
                represents=joint.iri,
                comment=f"placement of {joint.parent_frame} wrt {joint.parent}",
            )
            ctx.data(out, "pose", about=joint.name)
            ctx.op(
                "joint-pose",
                {"placement": placement, "q": ctx.board.get("q", joint.name), "pose": out},
                joint_params(joint),
                name=f"op_{out}",
                comment=f"{joint.type.value} joint {joint.name}: pose of {joint.child} wrt {joint.parent}",
            )
        ctx.board.put("pose", joint.child, out)


class RootPoseStep(Step):
    """Outward: pose of each body wrt the root (``X_<body>_<root>``)."""

    name = "root-pose"
    visits = ("edges",)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        rel = ctx.board.get("pose", joint.child)
        if joint.parent == ctx.model.root:
            ctx.board.put("pose_root", joint.child, rel)
            return
        out = ctx.data(f"X_{ctx.ident(joint.child)}_{ctx.ident(ctx.model.root)}", "pose", about=joint.child)
        ctx.op(
            "compose-pose",
            {"in1": ctx.board.get("pose_root", joint.parent), "in2": rel, "out": out},
            name=f"op_{out}",
            comment=f"{joint.child}: pose wrt {ctx.model.root}",
        )
        ctx.board.put("pose_root", joint.child, out)


class BodyOutputStep(Step):
    """Writes a per-body block (``slot``) of every non-root body to an output port."""

    name = "body-output"
    visits = ("nodes",)

    def __init__(self, slot: str, port: str, quantity: str, size: int, comment: str) -> None:
        self.slot, self.port_name, self.quantity, self.size, self.comment = slot, port, quantity, size, comment

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            names = tuple(b.name for b in ctx.model.bodies[1:])
            ctx.port(Port(self.port_name, "out", (len(names), self.size), self.quantity, names, self.comment))
            return
        src = ctx.board.get(self.slot, body.name)
        k = ctx.body_index[body.name]
        ctx.op(
            "output",
            {"from": src},
            {"port": self.port_name, "index": [k]},
            name=f"out_{self.port_name}_{ctx.ident(body.name)}",
            comment=f"{body.name}: {self.comment}",
        )


def frame_pose_wrt_root(ctx: SynthContext, frame: str) -> str:
    """The data block of ``frame``'s pose wrt the root: its body's ``pose_root`` (blackboard)
    composed with the frame's placement (the placement alone on the root, the body's pose when
    the placement is the identity)."""
    f = ctx.model.frame(frame)
    root = ctx.model.root
    if f.placement.is_identity() and f.body != root:
        return ctx.board.get("pose_root", f.body)
    fid = ctx.ident(f.name)
    placement = ctx.constant(
        f"X_{fid}_{ctx.ident(f.body)}", "pose", pose_value(f.placement), about=f.name, represents=f.iri
    )
    if f.body == root:
        return placement
    out = ctx.data(f"X_{fid}_{ctx.ident(root)}", "pose", about=f.name)
    ctx.op(
        "compose-pose",
        {"in1": ctx.board.get("pose_root", f.body), "in2": placement, "out": out},
        name=f"op_{out}",
        comment=f"frame {f.name}: pose wrt {root}",
    )
    return out


class FramePoseStep(Step):
    """Outward: pose of a named frame wrt the root, written to the port ``frame_pose``."""

    name = "frame-pose"
    visits = ("nodes",)

    def __init__(self, frame: str) -> None:
        self.frame = frame

    def node(self, ctx: SynthContext, body: Body) -> None:
        f = ctx.model.frame(self.frame)
        if _is_root(ctx, body):
            ctx.port(
                Port(
                    "frame_pose",
                    "out",
                    (12,),
                    "pose",
                    (f.name,),
                    f"pose of {f.name} wrt {ctx.model.root}: rotation column-major, then position",
                )
            )
        if body.name != f.body:
            return
        fid = ctx.ident(f.name)
        src = frame_pose_wrt_root(ctx, f.name)
        ctx.op(
            "output",
            {"from": src},
            {"port": "frame_pose", "index": []},
            name=f"out_frame_pose_{fid}",
            comment=f"frame {f.name}",
        )


class VelocityStep(Step):
    """Outward: twist of every body, ``v = X⁻¹ v_parent + S qd`` (child frame)."""

    name = "velocity"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            v = ctx.constant(
                f"v_{ctx.ident(body.name)}", "twist", ZERO_SPATIAL, about=body.name, comment="the root does not move"
            )
            ctx.board.put("twist", body.name, v)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        c = ctx.ident(joint.child)
        pose = ctx.board.get("pose", joint.child)
        vp = ctx.data(f"vp_{c}" if joint.dof else f"v_{c}", "twist", about=joint.child)
        ctx.op(
            "transform-twist-to-distal",
            {"pose": pose, "from": ctx.board.get("twist", joint.parent), "to": vp},
            name=f"op_{vp}",
            comment=f"{joint.child}: parent twist in the {joint.child} frame",
        )
        if joint.dof:
            vj = ctx.data(f"vj_{ctx.ident(joint.name)}", "twist", about=joint.name)
            ctx.op(
                "joint-twist",
                {"qd": ctx.board.get("qd", joint.name), "twist": vj},
                joint_params(joint),
                name=f"op_{vj}",
                comment=f"{joint.name}: joint twist",
            )
            v = ctx.data(f"v_{c}", "twist", about=joint.child)
            ctx.op("add-twist", {"in1": vp, "in2": vj, "out": v}, name=f"op_{v}", comment=f"{joint.child}: twist")
            vp = v
        ctx.board.put("twist", joint.child, vp)


class AccelerationStep(Step):
    """Outward: spatial acceleration ``a = X⁻¹ a_parent + S qdd + v × S qd`` (child frame).

    With ``gravity`` the root accelerates with ``-g`` (parameter ``gravity``), so inertial
    wrenches include the weight.
    """

    name = "acceleration"

    def __init__(self, gravity: bool = True, velocity: bool = True, joint_acceleration: bool = True) -> None:
        self.gravity, self.velocity, self.joint_acceleration = gravity, velocity, joint_acceleration

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            if self.gravity:
                g = [float(v) for v in ctx.parameters.get("gravity", (0.0, 0.0, -9.81))]
                value = {"angular": [0.0, 0.0, 0.0], "linear": [-v + 0.0 for v in g]}
                comment = "base acceleration -g (includes gravity)"
            else:
                value, comment = ZERO_SPATIAL, "the root does not move"
            a = ctx.constant(f"a_{ctx.ident(body.name)}", "acceleration-twist", value, about=body.name, comment=comment)
            ctx.board.put("acc", body.name, a)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        c, jn = ctx.ident(joint.child), ctx.ident(joint.name)
        terms = []
        ap = ctx.data(f"ap_{c}", "acceleration-twist", about=joint.child)
        ctx.op(
            "transform-acceleration-twist-to-distal",
            {"pose": ctx.board.get("pose", joint.child), "from": ctx.board.get("acc", joint.parent), "to": ap},
            name=f"op_{ap}",
            comment=f"{joint.child}: parent acceleration in the {joint.child} frame",
        )
        terms.append(ap)
        if joint.dof and self.joint_acceleration:
            aj = ctx.data(f"aj_{jn}", "acceleration-twist", about=joint.name)
            ctx.op(
                "joint-acceleration-twist",
                {"qdd": ctx.board.get("qdd", joint.name), "acc": aj},
                joint_params(joint),
                name=f"op_{aj}",
                comment=f"{joint.name}: S qdd",
            )
            terms.append(aj)
        if joint.dof and self.velocity:
            ab = ctx.data(f"ab_{jn}", "acceleration-twist", about=joint.name)
            ctx.op(
                "bias-acceleration",
                {"twist": ctx.board.get("twist", joint.child), "qd": ctx.board.get("qd", joint.name), "acc": ab},
                joint_params(joint),
                name=f"op_{ab}",
                comment=f"{joint.name}: v × S qd",
            )
            terms.append(ab)
        acc = terms[0]
        for k, t in enumerate(terms[1:], start=1):
            out = ctx.data(f"a_{c}" if k == len(terms) - 1 else f"a{k}_{c}", "acceleration-twist", about=joint.child)
            ctx.op(
                "add-acceleration-twist",
                {"in1": acc, "in2": t, "out": out},
                name=f"op_{out}",
                comment=f"{joint.child}: acceleration",
            )
            acc = out
        ctx.board.put("acc", joint.child, acc)


def _inertia_value(body: Body) -> dict:
    inertia = body.inertia
    assert inertia is not None  # every caller checks ``body.inertia is not None`` first
    m = float(inertia.mass)
    return {  # plain floats (no numpy: start-up time), the same numbers
        "mass": m,
        "first-moment": [m * float(v) for v in inertia.com],
        "rotational": [[float(v) for v in row] for row in inertia.about_origin_rows()],
    }


class InertialWrenchStep(Step):
    """Node: net wrench of the body itself ``f = I a + v ×* I v − f_ext`` (body frame).

    Every non-root body gets an aggregate ``f_<body>`` that :class:`WrenchPropagationStep`
    adds its children's wrenches to. With ``external`` an input port ``f_ext`` carries
    one external wrench per non-root body (in model body order).
    """

    name = "inertial-wrench"
    visits = ("nodes",)

    def __init__(self, velocity: bool = True, external: bool = False) -> None:
        self.velocity, self.external = velocity, external

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            if self.external:
                names = tuple(b.name for b in ctx.model.bodies[1:])
                ctx.port(
                    Port(
                        "f_ext",
                        "in",
                        (len(names), 6),
                        "wrench",
                        names,
                        "external wrench on each body: [torque; force] in the body frame, about its origin",
                    )
                )
            return
        b = ctx.ident(body.name)
        f = ctx.data(
            f"f_{b}",
            "wrench",
            about=body.name,
            represents=body.iri,
            value=ZERO_SPATIAL,
            comment=f"wrench {body.name} transmits to its parent joint",
        )
        ctx.board.put("wrench", body.name, f)
        if body.inertia is not None and body.inertia.mass > 0.0:
            inertia = ctx.constant(
                f"I_{b}",
                "rigid-body-inertia",
                _inertia_value(body),
                about=body.name,
                represents=body.iri,
                comment=f"inertia of {body.name} about its origin",
            )
            ctx.board.put("inertia", body.name, inertia)
            fi = ctx.data(f"fi_{b}", "wrench", about=body.name)
            if self.velocity:
                ctx.op(
                    "rigid-body-wrench",
                    {
                        "inertia": inertia,
                        "twist": ctx.board.get("twist", body.name),
                        "acc": ctx.board.get("acc", body.name),
                        "wrench": fi,
                    },
                    name=f"op_{fi}",
                    comment=f"{body.name}: I a + v ×* I v",
                )
            else:
                ctx.op(
                    "rbi-times-acceleration",
                    {"inertia": inertia, "acc": ctx.board.get("acc", body.name), "wrench": fi},
                    name=f"op_{fi}",
                    comment=f"{body.name}: I a",
                )
            ctx.op(
                "accumulate-wrench",
                {"aggregate": f, "element": fi},
                name=f"op_{f}_{fi}",
                comment=f"{body.name}: f += inertial wrench",
            )
        if self.external:
            fe = ctx.data(
                f"fext_{b}",
                "wrench",
                about=body.name,
                role="input",
                port={"name": "f_ext", "index": [ctx.body_index[body.name]]},
            )
            ctx.op(
                "subtract-wrench",
                {"in1": f, "in2": fe, "out": f},
                name=f"op_{f}_{fe}",
                comment=f"{body.name}: f -= f_ext",
            )


class WrenchPropagationStep(Step):
    """Inward edge: ``tau = Sᵀ f_child`` and ``f_parent += X f_child``."""

    name = "wrench-propagation"
    visits = ("edges",)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        f = ctx.board.get("wrench", joint.child)
        c = ctx.ident(joint.child)
        if joint.dof:
            tau = ctx.data(f"tau_{ctx.ident(joint.name)}", "joint-force", about=joint.name, represents=joint.iri)
            ctx.op(
                "joint-force-from-wrench",
                {"wrench": f, "force": tau},
                joint_params(joint),
                name=f"op_{tau}",
                comment=f"{joint.name}: joint force S^T f",
            )
            group = mimic_group(ctx, joint)
            if group is None:
                ctx.board.put("tau", joint.name, tau)
            else:
                self._mimic_force(ctx, joint, tau, *group)
        parent = ctx.board.find("wrench", joint.parent)
        if parent is not None:
            fp = ctx.data(f"fp_{c}", "wrench", about=joint.child)
            ctx.op(
                "transform-wrench-to-proximal",
                {"pose": ctx.board.get("pose", joint.child), "from": f, "to": fp},
                name=f"op_{fp}",
                comment=f"{joint.child}: wrench in the {joint.parent} frame",
            )
            ctx.op(
                "accumulate-wrench",
                {"aggregate": parent, "element": fp},
                name=f"op_{parent}_{fp}",
                comment=f"{joint.parent}: f += wrench of {joint.child}",
            )

    @staticmethod
    def _mimic_force(ctx: SynthContext, joint: Joint, tau: str, master: str, followers: tuple[str, ...]) -> None:
        """In a mimic group, the master's coordinate force ``tau_m + Σ kᵢ tau_i`` (``Gᵀ tau_full``),
        put on the blackboard as the master's ``tau`` once every member's force is known."""
        ctx.board.put("tau_joint", joint.name, tau)
        if not all(("tau_joint", n) in ctx.board for n in (master, *followers)):
            return
        total = ctx.board.get("tau_joint", master)
        for name in followers:
            out = ctx.data(f"tau_{ctx.ident(master)}_with_{ctx.ident(name)}", "joint-force", about=master)
            mimic = ctx.model.joint(name).mimic
            assert mimic is not None
            ctx.op(
                "add-scaled-joint-force",
                {"in1": total, "in2": ctx.board.get("tau_joint", name), "out": out},
                {"multiplier": float(mimic.multiplier)},
                name=f"op_{out}",
                comment=f"{master}: + the force of its mimic joint {name}",
            )
            total = out
        ctx.board.put("tau", master, total)


class JointForceOutputStep(Step):
    """Inward edge: writes ``tau_<joint>`` to the port ``tau``."""

    name = "joint-force-output"
    visits = ("edges",)

    def node(self, ctx: SynthContext, body: Body) -> None:
        if body.name == ctx.model.bodies[-1].name and not ctx.has_port("tau"):
            names = tuple(j.name for j in ctx.model.movable_joints())
            ctx.port(Port("tau", "out", (len(names),), "joint-force", names))

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        name = coordinate_ready(ctx, joint, "tau_output")
        if name is not None:
            ctx.op(
                "output",
                {"from": ctx.board.get("tau", name)},
                {"port": "tau", "index": [ctx.coordinate[name]]},
                name=f"out_tau_{ctx.ident(name)}",
                comment=f"{name}: torque output",
            )
