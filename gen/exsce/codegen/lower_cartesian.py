"""Lowerings of the Cartesian controller operators (damping, impedance, null-space projection).

Saturation by construction: a vector ``x`` limited to ``|x| ≤ L`` is scaled by

    s = L / fmax(n · (1 + 2⁻²⁰), fmax(L, TINY)),   n = sqrt(x · x) (computed),   L ≥ 0

so ``s = 1`` exactly (``L / L``) while the computed norm is below ``L / (1 + 2⁻²⁰)``, else
``s = L / (n (1 + 2⁻²⁰))``. In floating point with unit roundoff ``u`` (round to nearest) the
computed ``n`` is at least ``|x| (1 − 3u)``, and each scaled component ``fl(xᵢ s)`` is at most
``|xᵢ| s (1 + u)``, so the norm of the vector actually returned is at most
``L (1 + u)² / ((1 − u)(1 − 3u)(1 + 2⁻²⁰)) ≈ L (1 + 7u − 2⁻²⁰) < L`` whenever ``7u < 2⁻²⁰``:
double (u = 2⁻⁵³) and float (u = 2⁻²⁴) alike, with or without FMA contraction or x87 excess
precision (both only reduce the error). The price is a force at most 2⁻²⁰ ≈ 1e-6 (relative)
below the limit when saturated. ``TINY`` (1e-30, a normal float) keeps ``L = 0`` from
dividing 0 by 0; a negative limit counts as 0. A non-finite input gives a non-finite output
(the targets' NaN guards stop it); a norm that overflows gives ``s = 0``.
"""

from __future__ import annotations

from exsce.codegen.expr import ExprGraph
from exsce.codegen.lower import Lowerer, LoweringError, Spatial, register_lowering
from exsce.ir import Operator

#: (1 + 2⁻²⁰): the saturation margin (exact in float and double), see the module docstring.
SATURATION_MARGIN = 1.0 + 2.0**-20
#: The smallest positive denominator of a saturation scale or an LDLᵀ pivot (a normal float).
TINY = 1e-30
#: δ of the orientation error: below 1 + tr(R* Rᵀ) = δ (an error of more than 174.3°) its
#: magnitude falls continuously to 0 at 180° instead of dividing by ~0.
ORIENTATION_DELTA = 0.01

Vec = list[int]


def member(lw: Lowerer, block_name: str) -> list[int]:
    """The handles of a whole struct member read by an input block (``port.index == []``):
    one per element (row-major), ``[h]`` for a scalar member; folded to the defaults when
    ``lw.fold_params`` and the member is a parameter."""
    block = lw.algorithm.data[block_name]
    if block.role != "input" or block.port is None:
        raise LoweringError(f"data block {block_name}: not a struct member input")
    name = block.port["name"]
    port = lw.algorithm.port(name)
    size = 1
    for d in port.shape:
        size *= max(1, d)
    if lw.fold_params and name.startswith("params."):
        if port.default is None:
            raise LoweringError(f"input block {block_name}: the parameter {name} has no default to fold")
        return [lw.g.const(v) for v in port.default]
    if not port.shape:
        return [lw.g.input(name, ())]
    if len(port.shape) != 1:
        raise LoweringError(f"input block {block_name}: member {name} is not a vector")
    return [lw.g.input(name, (i,)) for i in range(size)]


def saturate(g: ExprGraph, x: Vec, limit: int) -> Vec:
    """``x`` scaled so that its norm is below ``limit`` (see the module docstring)."""
    lim = g.fmax(limit, g.zero)
    den = g.fmax(g.mul(g.norm(x), g.const(SATURATION_MARGIN)), g.fmax(lim, g.const(TINY)))
    s = g.div(lim, den)
    return g.scale(s, x)


def _hadamard(g: ExprGraph, a: Vec, b: Vec) -> Vec:
    return [g.mul(x, y) for x, y in zip(a, b, strict=True)]


@register_lowering("cartesian-damping-wrench")
def _damping(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    v: Spatial = lw.get(op.args["twist"])
    point = g.consts(op.params["point"])
    (fmax_,) = member(lw, op.args["max_force"])
    (vmax,) = member(lw, op.args["max_velocity"])
    vp = g.vadd(v.lin, g.cross(v.ang, point))
    # f = −F v_p / max(|v_p| (1 + 2⁻²⁰), v_max): −(F / v_max) v_p below v_max, |f| < F above
    lim = g.fmax(fmax_, g.zero)
    den = g.fmax(g.mul(g.norm(vp), g.const(SATURATION_MARGIN)), g.fmax(vmax, g.const(TINY)))
    s = g.div(lim, den)
    f = g.vneg(g.scale(s, vp))
    lw.set(op.args["wrench"], Spatial(g.cross(point, f), f))


def _columns(r: list[list[int]]) -> list[Vec]:
    return [[r[0][j], r[1][j], r[2][j]] for j in range(3)]


def orientation_error(g: ExprGraph, r: list[list[int]], r_ref: list[list[int]]) -> Vec:
    """``e_o = Σ rᵢ × r*ᵢ / √max(1 + Σ rᵢ·r*ᵢ, δ)`` (rotations given row by row).

    ``Σ rᵢ × r*ᵢ = 2 sin θ a`` and ``1 + Σ rᵢ·r*ᵢ = 1 + tr(R* Rᵀ) = 4 cos²(θ/2)`` for the error
    rotation ``R* Rᵀ = Rot(a, θ)`` (root axes), so ``e_o = 2 sin(θ/2) a = 2 ε`` (the vector part
    of its unit quaternion with a non-negative scalar part): ≈ θ a for small errors, along the
    shortest rotation and growing monotonically up to θ = 174.3° (δ = 0.01), then falling
    continuously to 0 at 180° (where every direction is as short). No branch, no division
    by ~0."""
    cols, cols_ref = _columns(r), _columns(r_ref)
    s = [g.zero] * 3
    c = g.one
    for a, b in zip(cols, cols_ref, strict=True):
        s = g.vadd(s, g.cross(a, b))
        c = g.add(c, g.dot(a, b))
    inv = g.div(g.one, g.sqrt(g.fmax(c, g.const(ORIENTATION_DELTA))))
    return g.scale(inv, s)


@register_lowering("cartesian-impedance-wrench")
def _impedance(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    r, p = lw.get(op.args["pose"]).materialize(g)
    rb, _ = lw.get(op.args["body_pose"]).materialize(g)
    vb: Spatial = lw.get(op.args["twist"])
    point = g.consts(op.params["point"])
    w = g.matvec(rb, vb.ang)
    v = g.matvec(rb, g.vadd(vb.lin, g.cross(vb.ang, point)))
    pr = member(lw, op.args["pose_ref"])
    r_ref = [[pr[3 * j + i] for j in range(3)] for i in range(3)]  # column-major
    p_ref = pr[9:12]
    tr = member(lw, op.args["twist_ref"])
    k_lin, d_lin, k_ang, d_ang = (member(lw, op.args[k]) for k in ("k_lin", "d_lin", "k_ang", "d_ang"))

    # diagonal stiffness and damping in the end frame's axes: x ↦ R (k ∘ (Rᵀ x))
    def local(k: Vec, x: Vec) -> Vec:
        return _hadamard(g, k, g.matTvec(r, x))

    f = g.matvec(r, g.vadd(local(k_lin, g.vsub(p_ref, p)), local(d_lin, g.vsub(tr[3:], v))))
    e_o = orientation_error(g, r, r_ref)
    m = g.matvec(r, g.vadd(local(k_ang, e_o), local(d_ang, g.vsub(tr[:3], w))))
    (fmax_,) = member(lw, op.args["max_force"])
    (mmax,) = member(lw, op.args["max_moment"])
    lw.set(op.args["wrench"], Spatial(saturate(g, m, mmax), saturate(g, f, fmax_)))


def _six(x: Spatial) -> Vec:
    return list(x.ang) + list(x.lin)


def _value(lw: Lowerer, name: str):
    """A block's current value; an accumulator never written yet starts from its constant value."""
    if name in lw.env:
        return lw.env[name]
    v = lw.algorithm.data[name].value
    if v is None:
        raise LoweringError(f"data block {name!r} is read before it is written")
    if isinstance(v, dict) and "matrix" in v:
        return [lw.g.consts(row) for row in v["matrix"]]
    return lw.g.consts(v)


@register_lowering("jacobian-gram-accumulate")
def _gram(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    a = _value(lw, op.args["aggregate"])
    c = _six(lw.get(op.args["column"]))
    out = [[g.zero] * 6 for _ in range(6)]
    for i in range(6):
        for j in range(i, 6):
            out[i][j] = out[j][i] = g.add(a[i][j], g.mul(c[i], c[j]))
    lw.set(op.args["aggregate"], out)


@register_lowering("jacobian-torque-accumulate")
def _jtau(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    a = _value(lw, op.args["aggregate"])
    c = _six(lw.get(op.args["column"]))
    t = lw.get(op.args["torque"])
    lw.set(op.args["aggregate"], [g.add(x, g.mul(ci, t)) for x, ci in zip(a, c, strict=True)])


def solve_spd(g: ExprGraph, a: list[list[int]], b: Vec) -> Vec:
    """``a⁻¹ b`` for a symmetric positive definite ``a`` (LDLᵀ, straight-line; pivots clamped at TINY)."""
    n = len(b)
    low = [[g.zero] * n for _ in range(n)]
    d: list[int] = []
    dinv: list[int] = []
    for j in range(n):
        dj = a[j][j]
        for k in range(j):
            dj = g.sub(dj, g.mul(g.mul(low[j][k], low[j][k]), d[k]))
        dj = g.fmax(dj, g.const(TINY))
        d.append(dj)
        dinv.append(g.div(g.one, dj))
        for i in range(j + 1, n):
            x = a[i][j]
            for k in range(j):
                x = g.sub(x, g.mul(g.mul(low[i][k], low[j][k]), d[k]))
            low[i][j] = g.mul(x, dinv[j])
    z = list(b)
    for i in range(n):
        for k in range(i):
            z[i] = g.sub(z[i], g.mul(low[i][k], z[k]))
    y = [g.mul(z[i], dinv[i]) for i in range(n)]
    for i in reversed(range(n)):
        for k in range(i + 1, n):
            y[i] = g.sub(y[i], g.mul(low[k][i], y[k]))
    return y


@register_lowering("null-space-wrench")
def _null_space(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    w = _six(lw.get(op.args["wrench"]))
    gram = _value(lw, op.args["gram"])
    rhs = _value(lw, op.args["rhs"])
    (lam,) = member(lw, op.args["lambda"])
    l2 = g.mul(lam, lam)
    a = [[g.add(gram[i][j], l2) if i == j else gram[i][j] for j in range(6)] for i in range(6)]
    y = solve_spd(g, a, rhs)
    u = g.vsub(w, y)
    lw.set(op.args["out"], Spatial(u[:3], u[3:]))


@register_lowering("cartesian-joint-torque")
def _joint_torque(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    c = _six(lw.get(op.args["column"]))
    u = _six(lw.get(op.args["wrench"]))
    lw.set(op.args["out"], g.add(g.add(lw.get(op.args["tau"]), g.dot(c, u)), lw.get(op.args["posture"])))


__all__ = ["ORIENTATION_DELTA", "SATURATION_MARGIN", "TINY", "member", "orientation_error", "saturate", "solve_spd"]
