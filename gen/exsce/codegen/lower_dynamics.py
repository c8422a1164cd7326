"""Lowerings of the dynamics operators (ABA, CRBA, Jacobian, joint PD; the Cartesian
controllers' in :mod:`exsce.codegen.lower_cartesian`).

A 6×6 (articulated or composite) inertia is a list of 6 rows of handles; it is
symmetric and only its upper triangle is computed (the lower one shares the handles).
"""

from __future__ import annotations

from exsce.codegen.expr import ExprGraph
from exsce.codegen.lower import Lowerer, LoweringError, Spatial, SymPose, register_lowering
from exsce.ir import Operator

Mat6 = list[list[int]]


def _subspace(g: ExprGraph, op: Operator) -> list[int]:
    """The joint's motion subspace S as 6 handles [angular; linear]."""
    a = g.consts(op.params["axis"])
    z = [g.zero] * 3
    if op.params["type"] == "revolute":
        return a + z
    if op.params["type"] == "prismatic":
        return z + a
    raise LoweringError(f"{op.name}: joint type {op.params['type']} has no motion subspace")


def _six(x: Spatial) -> list[int]:
    return list(x.ang) + list(x.lin)


def _spatial(v: list[int]) -> Spatial:
    return Spatial(v[:3], v[3:])


def mat6_vec(g: ExprGraph, m: Mat6, v: list[int]) -> list[int]:
    return [g.dot(row, v) for row in m]


def _symmetric(g: ExprGraph, upper) -> Mat6:
    """A symmetric matrix from ``upper(i, j)`` evaluated for ``i <= j`` only."""
    m = [[g.zero] * 6 for _ in range(6)]
    for i in range(6):
        for j in range(i, 6):
            m[i][j] = m[j][i] = upper(i, j)
    return m


def inertia_to_proximal(g: ExprGraph, pose: SymPose, m: Mat6) -> Mat6:
    """``Xᵀ M X`` factor by factor (``X`` maps parent motion to the child frame)."""
    for r, p in reversed(pose.factors):
        one = SymPose([(r, p)])
        cols = []
        for k in range(6):
            e = [g.zero] * 6
            e[k] = g.one
            w, v = one.motion_to_distal(g, e[:3], e[3:])
            a = mat6_vec(g, m, w + v)
            n, f = one.force_to_proximal(g, a[:3], a[3:])
            cols.append(n + f)
        m = _symmetric(g, lambda i, j, cols=cols: cols[j][i])
    return m


@register_lowering("transform-articulated-inertia-to-proximal")
def _ai_to_proximal(lw: Lowerer, op: Operator) -> None:
    lw.set(op.args["to"], inertia_to_proximal(lw.g, lw.get(op.args["pose"]), lw.get(op.args["from"])))


@register_lowering("accumulate-articulated-inertia")
def _ai_accumulate(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    a, b = lw.get(op.args["aggregate"]), lw.get(op.args["element"])
    lw.set(op.args["aggregate"], _symmetric(g, lambda i, j: g.add(a[i][j], b[i][j])))


@register_lowering("articulated-joint-projection")
def _aba_projection(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    m: Mat6 = lw.get(op.args["inertia"])
    p = _six(lw.get(op.args["bias"]))
    c = _six(lw.get(op.args["acc"]))
    tau = lw.get(op.args["tau"])
    s = _subspace(g, op)
    u_vec = mat6_vec(g, m, s)
    d = g.dot(s, u_vec)
    if g.value(d) == 0.0:
        where = "about" if op.params["type"] == "revolute" else "along"
        raise LoweringError(
            f"joint {op.params.get('joint', op.name)}: the bodies it moves have no inertia {where} its axis, "
            "so forward dynamics (ABA) is undefined (the mass matrix is singular)"
        )
    dinv = g.div(g.one, d)
    u = g.sub(tau, g.dot(s, p))
    ud = [g.mul(x, dinv) for x in u_vec]
    ia = _symmetric(g, lambda i, j: g.sub(m[i][j], g.mul(ud[i], u_vec[j])))
    axis = [k for k, x in enumerate(s) if g.value(x) != 0.0]
    if len(axis) == 1 and abs(g.value(s[axis[0]]) or 0.0) == 1.0:
        # S = ±e_k: Ia S = M S - U (Sᵀ U) / D = U - U = 0, so row and column k of Ia are zero (exactly, not
        # just to rounding): written as such, they cost nothing here nor in the transform to the parent
        k = axis[0]
        for j in range(6):
            ia[k][j] = ia[j][k] = g.zero
    ia_c = mat6_vec(g, ia, c)
    udu = g.mul(u, dinv)
    pa = [g.add(g.add(p[i], ia_c[i]), g.mul(u_vec[i], udu)) for i in range(6)]
    lw.set(op.args["U"], _spatial(u_vec))
    lw.set(op.args["d_inv"], dinv)
    lw.set(op.args["u"], u)
    lw.set(op.args["inertia_out"], ia)
    lw.set(op.args["bias_out"], _spatial(pa))


@register_lowering("articulated-joint-acceleration")
def _aba_acceleration(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    u_vec = _six(lw.get(op.args["U"]))
    a = _six(lw.get(op.args["acc"]))
    qdd = g.mul(g.sub(lw.get(op.args["u"]), g.dot(u_vec, a)), lw.get(op.args["d_inv"]))
    lw.set(op.args["qdd"], qdd)


def _skew_mul(g: ExprGraph, a: list[int], b: list[int]) -> list[list[int]]:
    """``[a]× [b]×`` = b aᵀ − (a·b) 1."""
    ab = g.dot(a, b)
    return [[g.sub(g.mul(b[i], a[j]), ab) if i == j else g.mul(b[i], a[j]) for j in range(3)] for i in range(3)]


def rigid_inertia_to_proximal(g: ExprGraph, pose: SymPose, inertia: dict) -> dict:
    """Rigid-body inertia (mass, h = m c, I about the origin) through the pose, factor by factor."""
    m, h, rot = inertia["mass"], inertia["h"], inertia["I"]
    for r, p in reversed(pose.factors):
        hr = g.matvec(r, h)
        a = [[g.dot(r[i], [rot[0][j], rot[1][j], rot[2][j]]) for j in range(3)] for i in range(3)]  # R I
        rir = [[g.zero] * 3 for _ in range(3)]
        ph, hp, pp = _skew_mul(g, p, hr), _skew_mul(g, hr, p), _skew_mul(g, p, p)
        for i in range(3):
            for j in range(i, 3):
                e = g.dot(a[i], r[j])  # (R I Rᵀ)[i][j]
                e = g.sub(g.sub(g.sub(e, ph[i][j]), hp[i][j]), g.mul(m, pp[i][j]))
                rir[i][j] = rir[j][i] = e
        h = g.vadd(hr, g.scale(m, p))
        rot = rir
    return {"mass": m, "h": h, "I": rot}


@register_lowering("transform-rigid-body-inertia-to-proximal")
def _rbi_to_proximal(lw: Lowerer, op: Operator) -> None:
    lw.set(op.args["to"], rigid_inertia_to_proximal(lw.g, lw.get(op.args["pose"]), lw.get(op.args["from"])))


@register_lowering("accumulate-rigid-body-inertia")
def _rbi_accumulate(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    a, b = lw.get(op.args["aggregate"]), lw.get(op.args["element"])
    rot = [[g.add(a["I"][i][j], b["I"][i][j]) for j in range(3)] for i in range(3)]
    lw.set(op.args["aggregate"], {"mass": g.add(a["mass"], b["mass"]), "h": g.vadd(a["h"], b["h"]), "I": rot})


@register_lowering("inertia-times-motion-subspace")
def _inertia_s(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    inertia = lw.get(op.args["inertia"])
    s = _subspace(g, op)
    if isinstance(inertia, dict):
        h, m = inertia["h"], inertia["mass"]
        w, v = s[:3], s[3:]
        n = g.vadd(g.matvec(inertia["I"], w), g.cross(h, v))
        f = g.vsub(g.scale(m, v), g.cross(h, w))
        lw.set(op.args["wrench"], Spatial(n, f))
    else:
        lw.set(op.args["wrench"], _spatial(mat6_vec(g, inertia, s)))


@register_lowering("jacobian-column")
def _jacobian_column(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    r, p = lw.get(op.args["pose"]).materialize(g)
    _, pe = lw.get(op.args["end"]).materialize(g)
    axis = g.matvec(r, g.consts(op.params["axis"]))
    if op.params["type"] == "revolute":
        lw.set(op.args["column"], Spatial(axis, g.cross(axis, g.vsub(pe, p))))
    elif op.params["type"] == "prismatic":
        lw.set(op.args["column"], Spatial([g.zero] * 3, axis))
    else:
        raise LoweringError(f"{op.name}: a fixed joint has no Jacobian column")


@register_lowering("output-column")
def _output_column(lw: Lowerer, op: Operator) -> None:
    port = lw.algorithm.port(op.params["port"])
    k = int(op.params["column"])
    values = _six(lw.get(op.args["from"]))
    if len(port.shape) != 2 or port.shape[0] != 6:
        raise LoweringError(f"{op.name}: port {port.name} is not a (6, n) matrix")
    for r, h in enumerate(values):
        lw.program.outputs.append((port.name, (r, k), h))


@register_lowering("mimic-coordinate")
def _mimic_coordinate(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    value = g.mul(g.const(float(op.params["multiplier"])), lw.get(op.args["from"]))
    offset = float(op.params.get("offset", 0.0))
    lw.set(op.args["out"], g.add(value, g.const(offset)) if offset else value)


@register_lowering("add-scaled-joint-force")
def _add_scaled_joint_force(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    scaled = g.mul(g.const(float(op.params["multiplier"])), lw.get(op.args["in2"]))
    lw.set(op.args["out"], g.add(lw.get(op.args["in1"]), scaled))


@register_lowering("joint-pd")
def _joint_pd(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    q, qd, tau, q_ref, qd_ref, kp, kd = (lw.get(op.args[k]) for k in ("q", "qd", "tau", "q_ref", "qd_ref", "kp", "kd"))
    lw.set(op.args["out"], g.add(g.add(tau, g.mul(kp, g.sub(q_ref, q))), g.mul(kd, g.sub(qd_ref, qd))))


# the Cartesian controllers' lowerings (registered on import)
from exsce.codegen import lower_cartesian as _lower_cartesian  # noqa: E402, F401
