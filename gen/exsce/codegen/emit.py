"""Emission: a lowered :class:`~exsce.codegen.lower.Program` as straight-line C99.

Live nodes of the expression DAG are emitted in creation order (a valid schedule):
a node gets a named ``const double`` (``const float`` with :data:`FLOAT`, see
:class:`Precision`) when it is used more than once, is a sine or
cosine, or carries a name hint from its data block (``v_link2_wz``); other nodes are
inlined into their single user. A comment names the operator (joint/body) whose
lowering first created each group of lines. The sines and cosines of all joint angles
are computed first, by one call of a vectorizable helper emitted into the same file.
"""

from __future__ import annotations

import itertools
import re
import struct
from collections.abc import Callable
from dataclasses import dataclass

from exsce.codegen.expr import ADD, CONST, COS, DIV, FMAX, FMIN, INPUT, MUL, NEG, SIN, SQRT, SUB, ExprGraph
from exsce.codegen.lower import Program
from exsce.ir import Algorithm, Port


def c_double(v: float) -> str:
    """A C literal that reads back as exactly ``v``."""
    s = repr(float(v))
    if "e" not in s and "." not in s:
        s += ".0"
    return s


def c_float(v: float) -> str:
    """The shortest ``float`` literal (``1.5f``) that reads back as ``v`` rounded to the nearest float."""
    try:
        target = struct.pack("<f", float(v))
    except OverflowError:
        raise ValueError(f"constant {v!r} does not fit a float") from None
    for digits in range(1, 10):
        s = f"{struct.unpack('<f', target)[0]:.{digits}g}"
        if struct.pack("<f", float(s)) == target:
            break
    if "e" not in s and "." not in s:
        s += ".0"
    return s + "f"


@dataclass(frozen=True)
class Precision:
    """The scalar type of generated code: the one place that decides types, literals and libm names."""

    name: str  # "double" or "float" (the --precision option)
    c_type: str

    def literal(self, v: float) -> str:
        """A C literal of this type that reads back as ``v`` (rounded to nearest for float)."""
        return c_float(v) if self.c_type == "float" else c_double(v)

    def fn(self, name: str) -> str:
        """The libm function ``name`` (``sin``) of this type (``sinf`` for float)."""
        return name + "f" if self.c_type == "float" else name


DOUBLE = Precision("double", "double")
FLOAT = Precision("float", "float")
PRECISIONS = {p.name: p for p in (DOUBLE, FLOAT)}


def port_declaration(port: Port, precision: Precision = DOUBLE) -> str:
    dims = [max(1, d) for d in port.shape]
    if port.group:  # a struct member: a plain array
        return f"{precision.c_type} {port.member}{''.join(f'[{d}]' for d in dims)}"
    first = f"[restrict static {dims[0]}]"
    rest = "".join(f"[{d}]" for d in dims[1:])
    const = "const " if port.direction == "in" else ""
    return f"{const}{precision.c_type} {port.name}{first}{rest}"


def groups(algorithm: Algorithm) -> list[str]:
    """The struct parameters of ``algorithm``: ``parameters["groups"]`` (declared even when
    no port is a member, e.g. a controller that reads no set-point) and the ports' groups."""
    out = list(algorithm.parameters.get("groups", ()))
    for p in algorithm.ports:
        if p.group and p.group not in out:
            out.append(p.group)
    return out


def group_type(algorithm: Algorithm, group: str) -> str:
    """The C type of the struct parameter ``group``: ``<function>_<group>``."""
    return f"{algorithm.name}_{group}"


def signature(algorithm: Algorithm, precision: Precision = DOUBLE) -> str:
    """``void name(inputs..., const <name>_<group> *restrict group..., outputs...)``."""
    plain = [p for p in algorithm.ports if not p.group]
    params = [port_declaration(p, precision) for p in plain if p.direction == "in"]
    params += [f"const {group_type(algorithm, g)} *restrict {g}" for g in groups(algorithm)]
    params += [port_declaration(p, precision) for p in plain if p.direction != "in"]
    return f"void {algorithm.name}({', '.join(params)})"


def struct_definitions(algorithm: Algorithm, precision: Precision = DOUBLE) -> list[str]:
    """C typedefs of the struct parameters (one member per port; an empty group gets a
    placeholder member, as C has no empty structs)."""
    out = []
    for g in groups(algorithm):
        members = [p for p in algorithm.ports if p.group == g]
        lines = [f"typedef struct {group_type(algorithm, g)} {{"]
        for p in members:
            what = f"{p.quantity}{' (' + p.comment + ')' if p.comment else ''}"
            lines.append(f"    {port_declaration(p, precision)}; /* {what} */")
        if not members:
            lines.append("    char unused; /* this function reads nothing from it */")
        lines.append(f"}} {group_type(algorithm, g)};")
        out.append("\n".join(lines))
    return out


def struct_defaults(algorithm: Algorithm, precision: Precision = DOUBLE) -> list[str]:
    """Definitions of ``const <type> <type>_default`` (the generation-time values)."""
    out = []
    for g in groups(algorithm):
        t = group_type(algorithm, g)
        members = [p for p in algorithm.ports if p.group == g]
        if not members:
            out.append(f"const {t} {t}_default = {{0}};")
            continue
        lines = [f"const {t} {t}_default = {{"]
        for p in members:
            size = 1
            for d in p.shape:
                size *= max(1, d)
            values = list(p.default) if p.default is not None else [0.0] * size
            if len(values) != size:
                raise ValueError(f"port {p.name}: {len(values)} default values for {size} elements")
            if not p.shape:  # a scalar member (C forbids braces around a scalar initializer)
                lines.append(f"    .{p.member} = {precision.literal(values[0])},")
                continue
            lines.append(f"    .{p.member} = {{{', '.join(precision.literal(v) for v in values)}}},")
        lines.append("};")
        out.append("\n".join(lines))
    return out


_ARRAY_PARAMETER = re.compile(r"\[restrict static (\d+)\]")
_POINTER_PARAMETER = re.compile(r"\*restrict ")


def portable_prototype(sig: str, macro: str) -> str:
    """``sig`` (a :func:`signature`) for the header: ``[restrict static n]`` becomes
    ``[<macro>_RESTRICT <macro>_STATIC(n)]`` (``restrict static n`` in C, ``n`` in C++), and
    ``*restrict`` ``*<macro>_RESTRICT``."""
    sig = _ARRAY_PARAMETER.sub(lambda m: f"[{macro}_RESTRICT {macro}_STATIC({m.group(1)})]", sig)
    return _POINTER_PARAMETER.sub(f"*{macro}_RESTRICT ", sig)


@dataclass
class Body:
    """Emitted function body: lines of C (without the enclosing braces)."""

    lines: list[str]
    statements: int
    sincos: int
    batched_trig: bool = False
    memset: bool = False  # the body calls memset (string.h)


_PREC = {ADD: 1, SUB: 1, MUL: 2, DIV: 2, NEG: 3}


def emit_body(
    program: Program,
    ports: list[Port],
    trig: str = "batch",
    precision: Precision = DOUBLE,
    writes: Callable[[str, tuple[int, ...]], bool] | None = None,
    lanes: int = 0,
) -> Body:
    """The statements of the function, in the scalar type of ``precision``.

    ``writes(port, index)``: the output elements the function writes (default: every element of every
    output port; the others are left untouched, e.g. the Jacobian's non-support columns).

    ``lanes=W`` (> 0): the body of a *lane function* that runs the same statements on W states at
    once, every port in structure-of-arrays form (``q[k][l]``: element k of state l, one more
    dimension of W): the statements sit in one loop over the lane index ``l`` which compilers
    vectorize (each lane does the arithmetic of the one-state body, in the same order, so the
    results are the same bit for bit); the body returns 1, or 0 without writing anything when a
    state's angle is outside the polynomial range of ``exsce_sincos_n`` (the file must then define
    ``exsce_sincos_fast``; the caller runs those states through the one-state function). No struct
    parameters.

    ``trig="batch"``: the sines and cosines of all input angles are computed by one call
    of ``exsce_sincos_n`` (``templates/sincos.c.j2``, vectorizable, ~2x faster than libm);
    ``"libm"``: ``sin``/``cos`` calls (gcc merges each pair into one ``sincos``).
    """
    real = precision.c_type
    if lanes and any(p.group for p in ports):
        raise ValueError("a lane function has no struct parameters")
    lane = "[l]" if lanes else ""
    g: ExprGraph = program.graph
    nodes = g.nodes
    outputs = [o for o in program.outputs if writes is None or writes(o[0], tuple(o[1]))]
    roots = [h for _, _, h in outputs]
    live = g.live(roots)
    uses = [0] * len(nodes)
    for h in range(len(nodes)):
        if live[h]:
            for o in g.operands(h):
                uses[o] += 1
    for h in roots:
        uses[h] += 1

    taken: set[str] = {p.group or p.name for p in ports}
    var: dict[int, str] = {}
    text: dict[int, str] = {}  # inlined expression text
    prec: dict[int, int] = {}
    counter = 0

    def ref(h: int) -> tuple[str, int]:
        if h in var:
            return var[h], 9
        if h in text:
            return text[h], prec[h]
        return expression(h)

    def expression(h: int) -> tuple[str, int]:
        n = nodes[h]
        kind = n[0]
        if kind == CONST:
            v = n[1]
            lit = precision.literal(v)
            return (lit, 9) if v >= 0 else (f"({lit})", 9)
        if kind == INPUT:  # "setpoint.q" is the member q of the struct parameter setpoint
            return n[1].replace(".", "->") + "".join(f"[{i}]" for i in n[2]) + lane, 9
        if kind in (SIN, COS):
            a, _ = ref(n[1])
            return f"{precision.fn(kind)}({a})", 9
        if kind == SQRT:  # C99 sqrt, fmax, fmin (libm; sqrtf, fmaxf, fminf in float)
            return f"{precision.fn(kind)}({ref(n[1])[0]})", 9
        if kind in (FMAX, FMIN):
            return f"{precision.fn(kind)}({ref(n[1])[0]}, {ref(n[2])[0]})", 9
        if kind == NEG:
            a, pa = ref(n[1])
            return (f"-{a}" if pa >= 2 else f"-({a})"), 3
        a, pa = ref(n[1])
        b, pb = ref(n[2])
        p = _PREC[kind]
        if pa < p:
            a = f"({a})"
        if pb < p or (kind in (SUB, DIV) and pb == p) or pb == 3:
            b = f"({b})"
        if pa == 3 and kind in (MUL, DIV):
            a = f"({a})"
        return f"{a} {kind} {b}", p

    lines: list[str] = []
    prelude: list[str] = []  # lanes: the lines before the loop over the lanes
    last_tag = None
    statements = 0
    sincos = 0
    batched = False
    if trig == "batch":
        angles: dict[int, int] = {}
        for h, n in enumerate(nodes):
            if live[h] and n[0] in (SIN, COS) and nodes[n[1]][0] in (INPUT, CONST):
                angles.setdefault(n[1], len(angles))
        if angles:
            batched = True
            k = len(angles)
            if lanes:  # in the prelude, for every lane at once
                prelude += [
                    f"/* sines and cosines of the joint angles of the {lanes} states, all at once */",
                    f"{real} trig_angle[{k}][{lanes}], trig_sin[{k}][{lanes}], trig_cos[{k}][{lanes}];",
                    f"for (l = 0; l < {lanes}; ++l) {{",
                    *(f"    trig_angle[{j}][l] = {expression(a)[0]};" for a, j in angles.items()),
                    "}",
                    "/* the one-state function's polynomial path for every state, or that function */",
                    f"if (!exsce_sincos_fast({k * lanes}, &trig_angle[0][0])) return 0;",
                    f"exsce_sincos_n({k * lanes}, &trig_angle[0][0], &trig_sin[0][0], &trig_cos[0][0]);",
                ]
            else:
                lines.append("/* sines and cosines of the joint angles, all at once */")
                lines.append(f"const {real} trig_angle[{k}] = {{{', '.join(expression(a)[0] for a in angles)}}};")
                lines.append(f"{real} trig_sin[{k}], trig_cos[{k}];")
                lines.append(f"exsce_sincos_n({k}, trig_angle, trig_sin, trig_cos);")
            statements += 1
            sincos += 1
            for h, n in enumerate(nodes):
                if live[h] and n[0] in (SIN, COS) and n[1] in angles:
                    base = program.names.get(h) or f"{n[0]}_{angles[n[1]]}"
                    name, j = base, 2
                    while name in taken:
                        name, j = f"{base}_{j}", j + 1
                    taken.add(name)
                    var[h] = name
                    lines.append(f"const {real} {name} = trig_{n[0]}[{angles[n[1]]}]{lane};")
    for h, n in enumerate(nodes):
        if not live[h] or n[0] in (CONST, INPUT) or h in var:
            continue
        e, p = expression(h)
        hinted = h in program.names
        if uses[h] > 1 or n[0] in (SIN, COS) or hinted:
            hint = program.names.get(h)
            if hint is None:
                counter += 1
                base = f"t{counter}"
            else:
                base = hint
            name, k = base, 2
            while name in taken:
                name, k = f"{base}_{k}", k + 1
            taken.add(name)
            var[h] = name
            tag = g.tags[h]
            if tag != last_tag:
                if lines:
                    lines.append("")
                lines.append(f"/* {tag} */")
                last_tag = tag
            lines.append(f"const {real} {name} = {e};")
            statements += 1
            sincos += n[0] in (SIN, COS)
        else:
            text[h], prec[h] = e, p
    lines.append("")
    lines.append("/* outputs */")
    order = {p.name: k for k, p in enumerate(ports)}
    written = {(port, tuple(index)) for port, index, _ in program.outputs}
    # every element of an output is written: those no operator writes are structural zeros
    # (e.g. the mass-matrix entries of two joints on different branches of a tree)
    zeros: list[tuple[str, tuple[int, ...], int | None]] = [
        (p.name, index, None)
        for p in ports
        if p.direction == "out" and not p.group
        for index in itertools.product(*(range(max(1, d)) for d in p.shape))
        if (p.name, index) not in written and (writes is None or writes(p.name, index))
    ]
    assigned: list[tuple[str, tuple[int, ...], int | None]] = [(p, tuple(i), h) for p, i, h in outputs]
    cleared = _cleared_ports(ports, zeros)
    for port_ in ports:
        if port_.name in cleared:
            dims = "][".join(str(d) for d in (*port_.shape, *([lanes] if lanes else [])))
            (prelude if lanes else lines).append(f"memset({port_.name}, 0, sizeof({real}[{dims}]));")
    zeros = [z for z in zeros if z[0] not in cleared]
    for port, index, value in sorted([*assigned, *zeros], key=lambda o: (order.get(o[0], len(order)), o[1])):
        if value is None:
            e = precision.literal(0.0)
        elif nodes[value][0] in (CONST, INPUT):
            e, _ = expression(value)
        else:
            e, _ = ref(value)
        lines.append(f"{port}{''.join(f'[{i}]' for i in index)}{lane} = {e};")
    if lanes:
        loop = [f"for (l = 0; l < {lanes}; ++l) {{", *(f"    {x}" if x else "" for x in lines), "}"]
        lines = ["int l;", *prelude, *loop, "return 1;"]
    return Body(lines, statements, sincos, batched, bool(cleared))


#: an output port of the mass matrix (quantity "joint-space-inertia") with at least this many structural
#: zeros is cleared by one memset before its non-zero entries are written, instead of one statement per
#: zero (measured in docs/code-shapes.md: a 100-joint star's unrolled CRBA 3.9 -> 1.7 us)
MEMSET_ZEROS = 400


def _cleared_ports(ports: list[Port], zeros: list[tuple[str, tuple[int, ...], int | None]]) -> set[str]:
    """The output ports cleared by memset: mass matrices with at least :data:`MEMSET_ZEROS` structural zeros."""
    count: dict[str, int] = {}
    for name, _, _ in zeros:
        count[name] = count.get(name, 0) + 1
    return {p.name for p in ports if p.quantity == "joint-space-inertia" and count.get(p.name, 0) >= MEMSET_ZEROS}
