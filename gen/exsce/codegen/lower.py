"""Lowering: evaluate an algorithm's schedule on symbolic scalars.

Every data block becomes a symbolic value (lists of :class:`~exsce.codegen.expr.ExprGraph`
handles); every operator has one lowering function. Constant blocks become folded
constants, so structural zeros and ones of the model disappear; the result is a
:class:`Program`: the expression DAG plus the output assignments (``tau[3] = h``).

Poses are kept *factored* (a list of rigid transforms, e.g. placement · joint motion):
transforming a vector through a pose applies the sparse factors one after the other,
which is cheaper than first multiplying them out. ``compose-pose`` multiplies out.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from exsce.codegen.expr import COS, INPUT, SIN, ExprGraph
from exsce.errors import ExsceError
from exsce.ir import Algorithm, DataBlock, Operator

Vec = list[int]
Mat = list[list[int]]


@dataclass
class SymPose:
    """A pose as a product of factors ``(R, p)`` (each: rotation rows, position)."""

    factors: list[tuple[Mat, Vec]]

    def materialize(self, g: ExprGraph) -> tuple[Mat, Vec]:
        r, p = self.factors[0]
        for r2, p2 in self.factors[1:]:
            p = g.vadd(g.matvec(r, p2), p)
            r = g.matmul(r, r2)
        return r, p

    def motion_to_distal(self, g: ExprGraph, w: Vec, v: Vec) -> tuple[Vec, Vec]:
        """Motion vector [w; v] given in the proximal frame, expressed in the distal frame."""
        for r, p in self.factors:
            v = g.matTvec(r, g.vadd(v, g.cross(w, p)))
            w = g.matTvec(r, w)
        return w, v

    def force_to_proximal(self, g: ExprGraph, n: Vec, f: Vec) -> tuple[Vec, Vec]:
        """Wrench [n; f] given in the distal frame, expressed in the proximal frame."""
        for r, p in reversed(self.factors):
            f = g.matvec(r, f)
            n = g.vadd(g.matvec(r, n), g.cross(p, f))
        return n, f


@dataclass
class Spatial:
    """A spatial vector [angular; linear]."""

    ang: Vec
    lin: Vec


@dataclass
class Program:
    """The lowered algorithm: expression DAG, named outputs and naming hints."""

    graph: ExprGraph
    outputs: list[tuple[str, tuple[int, ...], int]] = field(default_factory=list)  # (port, index, handle)
    names: dict[int, str] = field(default_factory=dict)  # handle -> preferred C name


class LoweringError(ExsceError):
    """The algorithm uses an operator or a data shape code generation does not know."""


Lowering = Callable[["Lowerer", Operator], None]
LOWERINGS: dict[str, Lowering] = {}


def register_lowering(operator: str) -> Callable[[Lowering], Lowering]:
    """Decorator: the lowering of ``operator`` (``fn(lowerer, op)``)."""

    def deco(fn: Lowering) -> Lowering:
        LOWERINGS[operator] = fn
        return fn

    return deco


class Lowerer:
    """Holds the symbolic environment while the schedule is evaluated."""

    def __init__(self, algorithm: Algorithm, fold_params: bool = False) -> None:
        self.algorithm = algorithm
        self.fold_params = fold_params
        self.g = ExprGraph()
        self.env: dict[str, Any] = {}
        self.program = Program(self.g)
        self.materialize_joint_poses = False

    # -- values of data blocks ---------------------------------------------------------------
    def initial(self, block: DataBlock) -> Any:
        g = self.g
        if block.role == "input":
            port = block.port or {}
            name, index = port["name"], list(port["index"])
            if self.fold_params and name.startswith("params."):
                return self._folded(name, index, block)
            if block.quantity in ("joint-position", "joint-velocity", "joint-acceleration", "joint-force"):
                return g.input(name, (index[0],))
            if block.quantity == "wrench":
                k = index[0]
                return Spatial([g.input(name, (k, i)) for i in range(3)], [g.input(name, (k, 3 + i)) for i in range(3)])
            if block.quantity == "scalar" or name.startswith(("setpoint.", "params.")):
                return g.input(name, tuple(index)) if index else g.input(name, (0,))
            raise LoweringError(f"input block {block.name}: unsupported quantity {block.quantity}")
        v = block.value
        if v is None:
            raise LoweringError(f"data block {block.name!r} is read before it is written")
        if block.quantity == "pose":
            return SymPose([([g.consts(row) for row in v["rotation"]], g.consts(v["position"]))])
        if block.quantity in ("twist", "acceleration-twist", "wrench"):
            return Spatial(g.consts(v["angular"]), g.consts(v["linear"]))
        if block.quantity == "rigid-body-inertia":
            return {
                "mass": g.const(v["mass"]),
                "h": g.consts(v["first-moment"]),
                "I": [g.consts(row) for row in v["rotational"]],
            }
        if block.quantity in ("joint-force", "scalar"):
            return g.const(v)
        if block.quantity == "articulated-inertia":
            m = [g.consts(row) for row in v["matrix"]]
            for i in range(6):
                for j in range(i):
                    m[i][j] = m[j][i]
            return m
        raise LoweringError(f"data block {block.name}: unsupported quantity {block.quantity}")

    def _folded(self, name: str, index: list[int], block: DataBlock) -> Any:
        """A parameter input folded to its default value (``fold_params``)."""
        port = self.algorithm.port(name)
        if port.default is None:
            raise LoweringError(f"input block {block.name}: the parameter {name} has no default to fold")
        flat = 0
        for d, i in zip(port.shape, index, strict=False):
            flat = flat * max(1, d) + i
        return self.g.const(port.default[flat])

    def get(self, name: str) -> Any:
        if name not in self.env:
            self.env[name] = self.initial(self.algorithm.data[name])
        return self.env[name]

    def set(self, name: str, value: Any) -> None:
        self.env[name] = value
        self._hint(name, value)

    def _hint(self, name: str, value: Any) -> None:
        names = self.program.names
        g = self.g

        def put(h: int, n: str) -> None:
            if h not in names and g.nodes[h][0] not in ("const", INPUT):
                names[h] = n

        if isinstance(value, Spatial):
            for axis, h in zip("xyz", value.ang, strict=True):
                put(h, f"{name}_w{axis}")
            for axis, h in zip("xyz", value.lin, strict=True):
                put(h, f"{name}_{axis}")
        elif isinstance(value, SymPose) and len(value.factors) == 1:
            r, p = value.factors[0]
            for i in range(3):
                for j in range(3):
                    put(r[i][j], f"{name}_r{i}{j}")
            for axis, h in zip("xyz", p, strict=True):
                put(h, f"{name}_{axis}")
        elif isinstance(value, int):
            put(value, name)

    def run(self) -> Program:
        for name in self.algorithm.schedule:
            op = self.algorithm.operators[name]
            fn = LOWERINGS.get(op.operator)
            if fn is None:
                raise LoweringError(f"no lowering for operator {op.operator!r} ({name})")
            self.g.tag = op.comment or name
            try:
                fn(self, op)
            except LoweringError:
                raise
            except Exception as exc:  # e.g. a user's lowering: report it at generation time
                raise LoweringError(
                    f"lowering of operator {name!r} ({op.operator}) failed: {type(exc).__name__}: {exc}"
                ) from exc
        return self.program


def lower(algorithm: Algorithm, fold_params: bool = False) -> Program:
    """Evaluate ``algorithm`` symbolically into a :class:`Program`.

    ``fold_params``: the members of the ``params`` struct parameter are compiled in as
    their default values (faster; the struct is then read by nothing)."""
    return Lowerer(algorithm, fold_params).run()


# -- joint helpers ---------------------------------------------------------------------------
def _axis_rotation(g: ExprGraph, axis: list[float], q: int, hint: str, names: dict[int, str]) -> Mat:
    """Rodrigues: R = c I + (1 - c) a aᵀ + s [a]×, with exact zeros of the axis exploited."""
    s, c = g.sin(q), g.cos(q)
    names.setdefault(s, f"s_{hint}")
    names.setdefault(c, f"c_{hint}")
    nonzero = [i for i, v in enumerate(axis) if v != 0.0]
    if len(nonzero) == 1 and abs(axis[nonzero[0]]) == 1.0:
        # rotation about ±x, ±y or ±z: the exact elementary rotation
        k = nonzero[0]
        i, j = (k + 1) % 3, (k + 2) % 3
        sk = s if axis[k] > 0 else g.neg(s)
        rows = [[g.zero] * 3 for _ in range(3)]
        rows[k][k] = g.one
        rows[i][i] = c
        rows[j][j] = c
        rows[i][j] = g.neg(sk)
        rows[j][i] = sk
        return rows
    a = g.consts(axis)
    one_c = g.sub(g.one, c)
    rows = []
    for i in range(3):
        row = []
        for j in range(3):
            e = g.mul(g.mul(a[i], a[j]), one_c)
            if i == j:
                e = g.add(c, e)
            row.append(e)
        rows.append(row)
    # + s [a]x
    rows[0][1] = g.sub(rows[0][1], g.mul(s, a[2]))
    rows[0][2] = g.add(rows[0][2], g.mul(s, a[1]))
    rows[1][0] = g.add(rows[1][0], g.mul(s, a[2]))
    rows[1][2] = g.sub(rows[1][2], g.mul(s, a[0]))
    rows[2][0] = g.sub(rows[2][0], g.mul(s, a[1]))
    rows[2][1] = g.add(rows[2][1], g.mul(s, a[0]))
    return rows


def _exact_axis(axis: list[float]) -> list[float]:
    return [float(v) for v in axis]


def _joint_motion(lw: Lowerer, op: Operator, rate: int) -> Spatial:
    g = lw.g
    a = g.consts(op.params["axis"])
    scaled = g.scale(rate, a)
    zero = [g.zero] * 3
    if op.params["type"] == "revolute":
        return Spatial(scaled, zero)
    if op.params["type"] == "prismatic":
        return Spatial(zero, scaled)
    raise LoweringError(f"{op.name}: joint type {op.params['type']} has no motion")


# -- lowerings -------------------------------------------------------------------------------
@register_lowering("joint-pose")
def _joint_pose(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    placement: SymPose = lw.get(op.args["placement"])
    kind = op.params["type"]
    offset = g.consts(op.params["offset"])
    identity = [[g.one, g.zero, g.zero], [g.zero, g.one, g.zero], [g.zero, g.zero, g.one]]
    hint = op.params.get("joint", op.name)
    from exsce.synth.framework import c_identifier

    hint = c_identifier(hint)
    if kind == "revolute":
        q = lw.get(op.args["q"])
        motion = (_axis_rotation(g, _exact_axis(op.params["axis"]), q, hint, lw.program.names), offset)
    elif kind == "prismatic":
        q = lw.get(op.args["q"])
        motion = (identity, g.vadd(offset, g.scale(q, g.consts(op.params["axis"]))))
    else:
        motion = (identity, offset)
    # Kept factored: measured faster on the Gen3 than multiplying the placement in once
    # (fewer dependent operations), see Lowerer.materialize_joint_poses.
    pose = SymPose([*list(placement.factors), motion])
    if lw.materialize_joint_poses:
        pose = SymPose([pose.materialize(g)])
    lw.set(op.args["pose"], pose)


@register_lowering("compose-pose")
def _compose_pose(lw: Lowerer, op: Operator) -> None:
    a: SymPose = lw.get(op.args["in1"])
    b: SymPose = lw.get(op.args["in2"])
    r, p = SymPose(a.factors + b.factors).materialize(lw.g)
    lw.set(op.args["out"], SymPose([(r, p)]))


@register_lowering("joint-twist")
def _joint_twist(lw: Lowerer, op: Operator) -> None:
    lw.set(op.args["twist"], _joint_motion(lw, op, lw.get(op.args["qd"])))


@register_lowering("joint-acceleration-twist")
def _joint_acc(lw: Lowerer, op: Operator) -> None:
    lw.set(op.args["acc"], _joint_motion(lw, op, lw.get(op.args["qdd"])))


@register_lowering("bias-acceleration")
def _bias(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    v: Spatial = lw.get(op.args["twist"])
    sq = _joint_motion(lw, op, lw.get(op.args["qd"]))
    # crm(v) m = [w × m_w; v × m_w + w × m_v]
    lw.set(op.args["acc"], Spatial(g.cross(v.ang, sq.ang), g.vadd(g.cross(v.lin, sq.ang), g.cross(v.ang, sq.lin))))


def _to_distal(lw: Lowerer, op: Operator) -> None:
    pose: SymPose = lw.get(op.args["pose"])
    x: Spatial = lw.get(op.args["from"])
    w, v = pose.motion_to_distal(lw.g, x.ang, x.lin)
    lw.set(op.args["to"], Spatial(w, v))


register_lowering("transform-twist-to-distal")(_to_distal)
register_lowering("transform-acceleration-twist-to-distal")(_to_distal)


def _add(lw: Lowerer, op: Operator) -> None:
    a: Spatial = lw.get(op.args["in1"])
    b: Spatial = lw.get(op.args["in2"])
    lw.set(op.args["out"], Spatial(lw.g.vadd(a.ang, b.ang), lw.g.vadd(a.lin, b.lin)))


for _n in ("add-twist", "add-acceleration-twist", "add-wrench"):
    register_lowering(_n)(_add)


@register_lowering("subtract-wrench")
def _sub(lw: Lowerer, op: Operator) -> None:
    a: Spatial = lw.get(op.args["in1"])
    b: Spatial = lw.get(op.args["in2"])
    lw.set(op.args["out"], Spatial(lw.g.vsub(a.ang, b.ang), lw.g.vsub(a.lin, b.lin)))


@register_lowering("accumulate-wrench")
def _accumulate(lw: Lowerer, op: Operator) -> None:
    a: Spatial = lw.get(op.args["aggregate"])
    b: Spatial = lw.get(op.args["element"])
    lw.set(op.args["aggregate"], Spatial(lw.g.vadd(a.ang, b.ang), lw.g.vadd(a.lin, b.lin)))


def _inertia_apply(g: ExprGraph, inertia: dict, w: Vec, v: Vec) -> tuple[Vec, Vec]:
    """I · [w; v] about the origin: [I_o w + h × v; m v − h × w] with h = m c."""
    h, m = inertia["h"], inertia["mass"]
    n = g.vadd(g.matvec(inertia["I"], w), g.cross(h, v))
    f = g.vsub(g.scale(m, v), g.cross(h, w))
    return n, f


@register_lowering("rbi-times-acceleration")
def _rbi_acc(lw: Lowerer, op: Operator) -> None:
    a: Spatial = lw.get(op.args["acc"])
    n, f = _inertia_apply(lw.g, lw.get(op.args["inertia"]), a.ang, a.lin)
    lw.set(op.args["wrench"], Spatial(n, f))


@register_lowering("inertial-bias-wrench")
def _bias_wrench(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    v: Spatial = lw.get(op.args["twist"])
    hn, hf = _inertia_apply(g, lw.get(op.args["inertia"]), v.ang, v.lin)
    # crf(v) h = [w × hn + v × hf; w × hf]
    lw.set(op.args["wrench"], Spatial(g.vadd(g.cross(v.ang, hn), g.cross(v.lin, hf)), g.cross(v.ang, hf)))


@register_lowering("rigid-body-wrench")
def _rigid_body_wrench(lw: Lowerer, op: Operator) -> None:
    """``I a + v ×* I v`` evaluated in the Newton-Euler form (fewer products than spatial algebra).

    With ``a`` the spatial acceleration, the origin's classical acceleration is ``a + w × v``;
    the COM's is ``a_c = a_O + ẇ × c + w × (w × c)``; ``F = m a_c`` and
    ``N_O = I_c ẇ + w × (I_c w) + c × F``.
    """
    g = lw.g
    block = lw.algorithm.data[op.args["inertia"]]
    m = float(block.value["mass"])
    com = [float(h) / m for h in block.value["first-moment"]]
    i_o = block.value["rotational"]
    # I_c = I_o - m (|c|² 1 - c cᵀ)
    cc = sum(x * x for x in com)
    i_c = [[float(i_o[r][k]) - m * ((cc if r == k else 0.0) - com[r] * com[k]) for k in range(3)] for r in range(3)]
    c = g.consts(com)
    ic = [g.consts(row) for row in i_c]
    v: Spatial = lw.get(op.args["twist"])
    a: Spatial = lw.get(op.args["acc"])
    w, wd = v.ang, a.ang
    a_o = g.vadd(a.lin, g.cross(w, v.lin))
    a_c = g.vadd(g.vadd(a_o, g.cross(wd, c)), g.cross(w, g.cross(w, c)))
    f = g.scale(g.const(m), a_c)
    n = g.vadd(g.vadd(g.matvec(ic, wd), g.cross(w, g.matvec(ic, w))), g.cross(c, f))
    lw.set(op.args["wrench"], Spatial(n, f))


@register_lowering("transform-wrench-to-proximal")
def _to_proximal(lw: Lowerer, op: Operator) -> None:
    pose: SymPose = lw.get(op.args["pose"])
    x: Spatial = lw.get(op.args["from"])
    n, f = pose.force_to_proximal(lw.g, x.ang, x.lin)
    lw.set(op.args["to"], Spatial(n, f))


@register_lowering("joint-force-from-wrench")
def _joint_force(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    x: Spatial = lw.get(op.args["wrench"])
    a = g.consts(op.params["axis"])
    part = x.ang if op.params["type"] == "revolute" else x.lin
    lw.set(op.args["force"], g.dot(a, part))


@register_lowering("output")
def _output(lw: Lowerer, op: Operator) -> None:
    g = lw.g
    port = lw.algorithm.port(op.params["port"])
    index = tuple(op.params["index"])
    value = lw.get(op.args["from"])
    if isinstance(value, SymPose):
        r, p = value.materialize(g)
        values = [r[i][j] for j in range(3) for i in range(3)] + list(p)  # column-major, then position
    elif isinstance(value, Spatial):
        values = list(value.ang) + list(value.lin)
    else:
        values = [value]
    if len(port.shape) == len(index):
        if len(values) != 1:
            raise LoweringError(f"{op.name}: port {port.name} element is scalar")
        lw.program.outputs.append((port.name, index, values[0]))
    else:
        if len(values) != port.shape[-1]:
            raise LoweringError(f"{op.name}: {len(values)} values for port {port.name}{list(port.shape)}")
        for i, h in enumerate(values):
            lw.program.outputs.append((port.name, (*index, i), h))


__all__ = [
    "COS",
    "LOWERINGS",
    "SIN",
    "Lowerer",
    "LoweringError",
    "Program",
    "Spatial",
    "SymPose",
    "lower",
    "register_lowering",
]
