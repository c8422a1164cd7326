"""Steps of the dynamics solvers: ABA forward dynamics, CRBA mass matrix, end-frame Jacobian.

Blackboard slots added here (besides those of :mod:`exsce.synth.framework`):

================  ======  ==============================================================
slot              entity  value
================  ======  ==============================================================
``tau_in``        joint   the joint force input of ABA (port ``tau``)
``art_inertia``   body    articulated inertia aggregate ``IA_<body>`` (6×6, body frame)
``art_bias``      body    articulated bias wrench aggregate ``pA_<body>``
``bias_acc``      joint   ``c = v × S qd`` of the joint (child frame)
``aba_U|aba_dinv|aba_u``  joint  ``U = Iᴬ S``, ``1/D``, ``u = τ − Sᵀ pᴬ``
``composite``     body    composite-rigid-body inertia aggregate ``IC_<body>`` (rigid-body form)
================  ======  ==============================================================

All 1-DoF joint projections are scalar (``D = Sᵀ Iᴬ S``), so the generated code stays
straight-line: one division per joint.
"""

from __future__ import annotations

from exsce.ir import Port
from exsce.model.index import Body, Joint
from exsce.synth.framework import Step, SynthContext
from exsce.synth.steps import ZERO_SPATIAL, _inertia_value, frame_pose_wrt_root, joint_params


def inertia_matrix(body: Body) -> list[list[float]]:
    """The 6×6 spatial inertia of ``body`` about its origin ([angular; linear]); zeros when massless."""
    m6 = [[0.0] * 6 for _ in range(6)]
    if body.inertia is not None and body.inertia.mass > 0.0:
        v = _inertia_value(body)
        h = v["first-moment"]
        hx = [[0.0, -h[2], h[1]], [h[2], 0.0, -h[0]], [-h[1], h[0], 0.0]]
        for i in range(3):
            for j in range(3):
                m6[i][j] = v["rotational"][i][j]
                m6[i][3 + j] = hx[i][j]
                m6[3 + i][j] = hx[j][i]
                m6[3 + i][3 + j] = v["mass"] * (1.0 if i == j else 0.0)
    return [[float(x) + 0.0 for x in row] for row in m6]


def _is_root(ctx: SynthContext, body: Body) -> bool:
    return body.name == ctx.model.root


class TorqueInputStep(Step):
    """Declares the joint-force input port ``tau`` (blocks ``tau_in_<joint>``, slot ``tau_in``)."""

    name = "torque-input"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            names = tuple(j.name for j in ctx.model.movable_joints())
            ctx.port(Port("tau", "in", (len(names),), "joint-force", names))

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if joint.dof:
            name = ctx.data(
                f"tau_in_{ctx.ident(joint.name)}",
                "joint-force",
                about=joint.name,
                represents=joint.iri,
                role="input",
                port={"name": "tau", "index": [ctx.coordinate[joint.name]]},
            )
            ctx.board.put("tau_in", joint.name, name)


class ArticulatedInitStep(Step):
    """ABA pass 1 (outward, after velocities): ``Iᴬ = I``, ``pᴬ = v ×* I v``, ``c = v × S qd``."""

    name = "articulated-init"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            return
        b = ctx.ident(body.name)
        ia = ctx.data(f"IA_{b}", "articulated-inertia", about=body.name, value={"matrix": inertia_matrix(body)})
        pa = ctx.data(f"pA_{b}", "wrench", about=body.name, value=ZERO_SPATIAL)
        ctx.board.put("art_inertia", body.name, ia)
        ctx.board.put("art_bias", body.name, pa)
        if body.inertia is not None and body.inertia.mass > 0.0:
            inertia = ctx.constant(
                f"I_{b}", "rigid-body-inertia", _inertia_value(body), about=body.name, represents=body.iri
            )
            fb = ctx.data(f"fb_{b}", "wrench", about=body.name)
            ctx.op(
                "inertial-bias-wrench",
                {"inertia": inertia, "twist": ctx.board.get("twist", body.name), "wrench": fb},
                name=f"op_{fb}",
                comment=f"{body.name}: v ×* I v",
            )
            ctx.op(
                "accumulate-wrench",
                {"aggregate": pa, "element": fb},
                name=f"op_{pa}_{fb}",
                comment=f"{body.name}: pA += v ×* I v",
            )

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        if not joint.dof:
            return
        c = ctx.data(f"c_{ctx.ident(joint.name)}", "acceleration-twist", about=joint.name)
        ctx.op(
            "bias-acceleration",
            {"twist": ctx.board.get("twist", joint.child), "qd": ctx.board.get("qd", joint.name), "acc": c},
            joint_params(joint),
            name=f"op_{c}",
            comment=f"{joint.name}: c = v × S qd",
        )
        ctx.board.put("bias_acc", joint.name, c)


class ArticulatedInwardStep(Step):
    """ABA pass 2 (inward edges): project the child's articulated inertia through the joint."""

    name = "articulated-inward"
    visits = ("edges",)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        c, jn = ctx.ident(joint.child), ctx.ident(joint.name)
        ia = ctx.board.get("art_inertia", joint.child)
        pa = ctx.board.get("art_bias", joint.child)
        if joint.dof:
            u_vec = ctx.data(f"U_{jn}", "wrench", about=joint.name)
            dinv = ctx.data(f"dinv_{jn}", "scalar", about=joint.name)
            u = ctx.data(f"u_{jn}", "joint-force", about=joint.name)
            ia_out = ctx.data(f"Ia_{c}", "articulated-inertia", about=joint.child)
            pa_out = ctx.data(f"pa_{c}", "wrench", about=joint.child)
            ctx.op(
                "articulated-joint-projection",
                {
                    "inertia": ia,
                    "bias": pa,
                    "acc": ctx.board.get("bias_acc", joint.name),
                    "tau": ctx.board.get("tau_in", joint.name),
                    "U": u_vec,
                    "d_inv": dinv,
                    "u": u,
                    "inertia_out": ia_out,
                    "bias_out": pa_out,
                },
                joint_params(joint),
                name=f"op_aba_{jn}",
                comment=f"{joint.name}: articulated-body projection",
            )
            ctx.board.put("aba_U", joint.name, u_vec)
            ctx.board.put("aba_dinv", joint.name, dinv)
            ctx.board.put("aba_u", joint.name, u)
            ia, pa = ia_out, pa_out
        parent_ia = ctx.board.find("art_inertia", joint.parent)
        if parent_ia is None:
            return
        pose = ctx.board.get("pose", joint.child)
        iap = ctx.data(f"IAp_{c}", "articulated-inertia", about=joint.child)
        ctx.op(
            "transform-articulated-inertia-to-proximal",
            {"pose": pose, "from": ia, "to": iap},
            name=f"op_{iap}",
            comment=f"{joint.child}: articulated inertia in the {joint.parent} frame",
        )
        ctx.op(
            "accumulate-articulated-inertia",
            {"aggregate": parent_ia, "element": iap},
            name=f"op_{parent_ia}_{iap}",
            comment=f"{joint.parent}: IA += that of {joint.child}",
        )
        pap = ctx.data(f"pAp_{c}", "wrench", about=joint.child)
        ctx.op(
            "transform-wrench-to-proximal",
            {"pose": pose, "from": pa, "to": pap},
            name=f"op_{pap}",
            comment=f"{joint.child}: articulated bias wrench in the {joint.parent} frame",
        )
        parent_pa = ctx.board.get("art_bias", joint.parent)
        ctx.op(
            "accumulate-wrench",
            {"aggregate": parent_pa, "element": pap},
            name=f"op_{parent_pa}_{pap}",
            comment=f"{joint.parent}: pA += that of {joint.child}",
        )


class ArticulatedOutwardStep(Step):
    """ABA pass 3 (outward): ``a' = X a_parent + c``, ``qdd = (u − Uᵀ a') / D``, ``a = a' + S qdd``.

    The root accelerates with ``[0; −g]``; ``qdd`` is written to the output port ``qdd``.
    """

    name = "articulated-outward"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if _is_root(ctx, body):
            names = tuple(j.name for j in ctx.model.movable_joints())
            ctx.port(Port("qdd", "out", (len(names),), "joint-acceleration", names))
            g = [float(v) for v in ctx.parameters.get("gravity", (0.0, 0.0, -9.81))]
            a = ctx.constant(
                f"a_{ctx.ident(body.name)}",
                "acceleration-twist",
                {"angular": [0.0, 0.0, 0.0], "linear": [-v + 0.0 for v in g]},
                about=body.name,
                comment="base acceleration -g (includes gravity)",
            )
            ctx.board.put("acc", body.name, a)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        c, jn = ctx.ident(joint.child), ctx.ident(joint.name)
        ap = ctx.data(f"ap_{c}" if joint.dof else f"a_{c}", "acceleration-twist", about=joint.child)
        ctx.op(
            "transform-acceleration-twist-to-distal",
            {"pose": ctx.board.get("pose", joint.child), "from": ctx.board.get("acc", joint.parent), "to": ap},
            name=f"op_{ap}",
            comment=f"{joint.child}: parent acceleration in the {joint.child} frame",
        )
        if not joint.dof:
            ctx.board.put("acc", joint.child, ap)
            return
        a1 = ctx.data(f"a1_{c}", "acceleration-twist", about=joint.child)
        ctx.op(
            "add-acceleration-twist",
            {"in1": ap, "in2": ctx.board.get("bias_acc", joint.name), "out": a1},
            name=f"op_{a1}",
            comment=f"{joint.child}: a' = X a_parent + c",
        )
        qdd = ctx.data(f"qdd_{jn}", "joint-acceleration", about=joint.name, represents=joint.iri)
        ctx.op(
            "articulated-joint-acceleration",
            {
                "U": ctx.board.get("aba_U", joint.name),
                "d_inv": ctx.board.get("aba_dinv", joint.name),
                "u": ctx.board.get("aba_u", joint.name),
                "acc": a1,
                "qdd": qdd,
            },
            joint_params(joint),
            name=f"op_{qdd}",
            comment=f"{joint.name}: qdd = (u - U^T a') / D",
        )
        ctx.op(
            "output",
            {"from": qdd},
            {"port": "qdd", "index": [ctx.coordinate[joint.name]]},
            name=f"out_qdd_{jn}",
            comment=f"{joint.name}: joint acceleration output",
        )
        aj = ctx.data(f"aj_{jn}", "acceleration-twist", about=joint.name)
        ctx.op(
            "joint-acceleration-twist",
            {"qdd": qdd, "acc": aj},
            joint_params(joint),
            name=f"op_{aj}",
            comment=f"{joint.name}: S qdd",
        )
        a = ctx.data(f"a_{c}", "acceleration-twist", about=joint.child)
        ctx.op("add-acceleration-twist", {"in1": a1, "in2": aj, "out": a}, name=f"op_{a}", comment=f"{joint.child}")
        ctx.board.put("acc", joint.child, a)


class CompositeInertiaStep(Step):
    """CRBA (inward): composite inertias ``IC`` and the mass matrix ``M`` (port ``M``, n×n).

    At joint ``i`` (child subtree complete): ``F = IC_child S_i``, ``M[i][i] = S_iᵀ F``;
    then ``F`` is carried to the root, ``M[i][j] = M[j][i] = S_jᵀ F`` for every ancestor
    joint ``j``. The full symmetric matrix is written.
    """

    name = "composite-inertia"

    def node(self, ctx: SynthContext, body: Body) -> None:
        if body.name == ctx.model.bodies[-1].name and not ctx.has_port("M"):
            names = tuple(j.name for j in ctx.model.movable_joints())
            ctx.port(Port("M", "out", (len(names), len(names)), "joint-space-inertia", names, "M[i][j], symmetric"))
        if _is_root(ctx, body):
            return
        if body.inertia is not None and body.inertia.mass > 0.0:
            value = _inertia_value(body)
        else:
            value = {"mass": 0.0, "first-moment": [0.0] * 3, "rotational": [[0.0] * 3 for _ in range(3)]}
        ic = ctx.data(f"IC_{ctx.ident(body.name)}", "rigid-body-inertia", about=body.name, value=value)
        ctx.board.put("composite", body.name, ic)

    def edge(self, ctx: SynthContext, joint: Joint) -> None:
        c, jn = ctx.ident(joint.child), ctx.ident(joint.name)
        ic = ctx.board.get("composite", joint.child)
        if joint.dof:
            i = ctx.coordinate[joint.name]
            f = ctx.data(f"F_{jn}", "wrench", about=joint.name)
            ctx.op(
                "inertia-times-motion-subspace",
                {"inertia": ic, "wrench": f},
                joint_params(joint),
                name=f"op_{f}",
                comment=f"{joint.name}: F = IC S",
            )
            self._entry(ctx, joint, joint, f, i)
            body, k = joint.child, 0
            while body != ctx.model.root:
                pj = ctx.parent_joint[body]
                if pj.parent == ctx.model.root:
                    break
                k += 1
                fp = ctx.data(f"F_{jn}_{k}", "wrench", about=joint.name)
                ctx.op(
                    "transform-wrench-to-proximal",
                    {"pose": ctx.board.get("pose", pj.child), "from": f, "to": fp},
                    name=f"op_{fp}",
                    comment=f"{joint.name}: F in the {pj.parent} frame",
                )
                f = fp
                upper = ctx.parent_joint[pj.parent]
                if upper.dof:
                    self._entry(ctx, joint, upper, f, i)
                body = pj.parent
        parent = ctx.board.find("composite", joint.parent)
        if parent is not None:
            icp = ctx.data(f"ICp_{c}", "rigid-body-inertia", about=joint.child)
            ctx.op(
                "transform-rigid-body-inertia-to-proximal",
                {"pose": ctx.board.get("pose", joint.child), "from": ic, "to": icp},
                name=f"op_{icp}",
                comment=f"{joint.child}: composite inertia in the {joint.parent} frame",
            )
            ctx.op(
                "accumulate-rigid-body-inertia",
                {"aggregate": parent, "element": icp},
                name=f"op_{parent}_{icp}",
                comment=f"{joint.parent}: IC += that of {joint.child}",
            )

    @staticmethod
    def _entry(ctx: SynthContext, joint: Joint, other: Joint, f: str, i: int) -> None:
        j = ctx.coordinate[other.name]
        jn, on = ctx.ident(joint.name), ctx.ident(other.name)
        m = ctx.data(f"M_{jn}_{on}", "joint-force", about=joint.name)
        ctx.op(
            "joint-force-from-wrench",
            {"wrench": f, "force": m},
            joint_params(other),
            name=f"op_{m}",
            comment=f"M[{other.name}][{joint.name}] = S^T F",
        )
        for a, b in sorted({(i, j), (j, i)}):
            ctx.op(
                "output",
                {"from": m},
                {"port": "M", "index": [a, b]},
                name=f"out_M_{a}_{b}",
                comment=f"M[{a}][{b}]",
            )


class JacobianStep(Step):
    """Outward (after root poses): the LOCAL_WORLD_ALIGNED Jacobian of a frame, port ``J`` (6×n).

    ``J[r][k]``: row ``r`` of ``[ω; v]`` (angular first, root-frame axes, ``v`` the
    velocity of the frame's origin), column ``k`` the joint coordinate. Joints that do
    not move the frame have zero columns.
    """

    name = "jacobian"
    visits = ("nodes",)

    def __init__(self, frame: str) -> None:
        self.frame = frame

    def node(self, ctx: SynthContext, body: Body) -> None:
        model = ctx.model
        f = model.frame(self.frame)
        movable = model.movable_joints()
        if _is_root(ctx, body):
            ctx.port(
                Port(
                    "J",
                    "out",
                    (6, len(movable)),
                    "jacobian",
                    ("wx", "wy", "wz", "vx", "vy", "vz"),
                    f"LOCAL_WORLD_ALIGNED Jacobian of {f.name}: rows [angular; linear] in root axes, columns joints",
                ),
            )
        if body.name != f.body:
            return
        ancestors: set[str] = set()
        b = body.name
        while b != model.root:
            pj = ctx.parent_joint[b]
            ancestors.add(pj.name)
            b = pj.parent
        end = frame_pose_wrt_root(ctx, f.name) if ancestors else None
        zero = None
        for j in movable:
            k = ctx.coordinate[j.name]
            if j.name in ancestors:
                assert end is not None  # set above whenever ``ancestors`` is non-empty
                col = ctx.data(f"J_{ctx.ident(j.name)}", "twist", about=j.name)
                ctx.op(
                    "jacobian-column",
                    {"pose": ctx.board.get("pose_root", j.child), "end": end, "column": col},
                    joint_params(j),
                    name=f"op_{col}",
                    comment=f"{j.name}: Jacobian column",
                )
            else:
                if zero is None:
                    zero = ctx.constant("J_zero", "twist", ZERO_SPATIAL, comment="joints that do not move the frame")
                col = zero
            ctx.op(
                "output-column",
                {"from": col},
                {"port": "J", "column": k},
                name=f"out_J_{k}",
                comment=f"{j.name}: column {k} of J",
            )
