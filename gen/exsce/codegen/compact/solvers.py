# ruff: noqa: E501  (lines of generated C)
"""One builder per built-in solver: the tables it reads and the body of its C function."""

from __future__ import annotations

from exsce.codegen.compact.emitter import Emitter, ind
from exsce.codegen.compact.tables import PRISMATIC, principal_form

Lines = list[str]


def _outward(e: Emitter, body: Lines) -> Lines:
    return [f"for (i = 0; i < {e.n}; i++) {{", "    const int s = i + 1, ps = seg_parent[i];", *ind(body), "}"]


def _inward(e: Emitter, body: Lines) -> Lines:
    return [f"for (i = {e.n} - 1; i >= 0; i--) {{", "    const int s = i + 1, ps = seg_parent[i];", *ind(body), "}"]


def _by_kind(e: Emitter, rev: Lines, pri: Lines) -> Lines:
    """``rev`` for a revolute segment ``i``, ``pri`` for a prismatic one (no branch without prismatic joints)."""
    if not e.t.has_prismatic:
        return rev
    if all(s.kind == PRISMATIC for s in e.t.segments):
        return pri
    return ["if (seg_kind[i] == 0) {", *ind(rev), "} else {", *ind(pri), "}"]


def _zero(dst: str, n: int, z: str) -> str:
    return " ".join(f"{dst}[{k}] = {z};" for k in range(n))


def _end_table(e: Emitter, end: tuple[int, list[float]], name: str) -> Lines:
    slot, c = end
    return [
        *e._table("end_c", [c], [name], "pose of the end frame in its segment's aligned frame"),
        "/* slot of the end frame's segment (0: the root) */",
        f"static const int end_slot = {slot};",
    ]


def _bodies_convert(e: Emitter, port: str, src: str) -> Lines:
    """port[k] = the motion vector src[slot] expressed in body k's frame (all bodies)."""
    if all(b.identity for b in e.t.bodies):
        return [
            f"for (k = 0; k < {len(e.t.bodies)}; k++) {{",
            f"    for (i = 0; i < 6; i++) {port}[k][i] = {src}[body_slot[k]][i];",
            "}",
        ]
    conv = [
        "const {T} *restrict c = body_c[k], *restrict x = " + src + "[body_slot[k]];",
        *e.to_distal("c", "(c + 9)", "x", f"{port}[k]"),
    ]
    return [f"for (k = 0; k < {len(e.t.bodies)}; k++) {{", *ind(conv), "}"]


def _velocity(e: Emitter, qd: str = "qd") -> Lines:
    """V[s] = X⁻¹ V[ps] + S qd (inside the outward loop, after the local pose r, p)."""
    return [
        *e.to_distal("r", "p", "V[ps]", "V[s]"),
        *_by_kind(e, [f"V[s][2] += {e.vexpr(qd)};"], [f"V[s][5] += {e.vexpr(qd)};"]),
    ]


def _acceleration(e: Emitter, velocity: bool, qdd: bool) -> Lines:
    """A[s] = X⁻¹ A[ps] (+ S qdd) (+ V[s] × S qd), inside the outward loop (the to_distal temporaries t0..t2
    are scoped in a block)."""
    rev: Lines = []
    pri: Lines = []
    a, v = e.vexpr("qdd"), e.vexpr("qd")
    if qdd:
        rev.append(f"A[s][2] += {a};")
        pri.append(f"A[s][5] += {a};")
    if velocity:
        rev += [
            f"A[s][0] += V[s][1] * {v}; A[s][1] -= V[s][0] * {v};",
            f"A[s][3] += V[s][4] * {v}; A[s][4] -= V[s][3] * {v};",
        ]
        pri += [f"A[s][3] += V[s][1] * {v}; A[s][4] -= V[s][0] * {v};"]
    return ["{", *ind(e.to_distal("r", "p", "A[ps]", "A[s]")), "}", *(_by_kind(e, rev, pri) if rev else [])]


def _base_twist(e: Emitter, dst: str, src: str) -> Lines:
    """dst (spatial, [angular; linear]) = the floating base's qd/qdd entries (Pinocchio: [linear; angular])."""
    return [
        f"{dst}[0] = {src}[3]; {dst}[1] = {src}[4]; {dst}[2] = {src}[5];",
        f"{dst}[3] = {src}[0]; {dst}[4] = {src}[1]; {dst}[5] = {src}[2];",
    ]


def _root_motion(e: Emitter, dst: str, src: str | None) -> Lines:
    """Slot 0's twist or acceleration in its own frame: zero for a fixed root, the base's from ``src``."""
    if e.floating and src is not None:
        return _base_twist(e, dst, src)
    return [_zero(dst, 6, e.lit(0.0))]


# -- the solvers ----------------------------------------------------------------------------------
def _compose_cm(out: str, x: str, r: str, p: str) -> Lines:
    """out[12] = x · (r, p): x and out column-major rotation then position (as body_pose), r row-major."""
    lines = [
        f"{out}[{3 * c + a}] = {x}[{a}] * {r}[{c}] + {x}[{3 + a}] * {r}[{3 + c}] + {x}[{6 + a}] * {r}[{6 + c}];"
        for c in range(3)
        for a in range(3)
    ]
    lines += [
        f"{out}[{9 + a}] = {x}[{9 + a}] + {x}[{a}] * {p}[0] + {x}[{3 + a}] * {p}[1] + {x}[{6 + a}] * {p}[2];"
        for a in range(3)
    ]
    return lines


def _fpk_homes(e: Emitter) -> tuple[list[int], list[int]]:
    """Where fpk keeps each segment's pose: the entry of body_pose of its first body whose frame is the
    segment's frame (k >= 0), else row ``-1 - k`` of a scratch array; and the bodies computed afterwards
    from their segment's pose (the others: welded to the root, or with a frame of their own)."""
    homes: list[int] = []
    taken: set[int] = set()
    scratch = 0
    for i in range(e.n):
        k = next((k for k, b in enumerate(e.t.bodies) if b.segment == i and b.identity), None)
        if k is None:
            homes.append(-1 - scratch)
            scratch += 1
        else:
            homes.append(k)
            taken.add(k)
    return homes, [k for k in range(len(e.t.bodies)) if k not in taken]


def fpk(e: Emitter, end: tuple[int, list[float]], end_name: str) -> tuple[Lines, Lines]:
    """Each segment's world pose computed straight into body_pose (column-major) where a body's frame is
    the segment's frame (no copy), else into a scratch row; the other bodies and the end frame from those."""
    n = e.n
    homes, rest = _fpk_homes(e)
    scratch = sum(1 for k in homes if k < 0)
    tables = e.segment_tables(False) + e.body_tables(any(not e.t.bodies[k].identity for k in rest))
    tables += _end_table(e, end, end_name)
    if scratch < n or n == 0:
        tables += e._int_table(
            "seg_home",
            homes,
            "where each segment's pose is computed: the body whose frame is the segment's (k >= 0), "
            "else row -1 - k of X",
        )
    if rest:
        tables += e._int_table("body_rest", rest, "the bodies computed from their segment's pose afterwards")
    one, zero = e.lit(1.0), e.lit(0.0)
    body = [
        "int i, k;" if rest else "int i;",
        *e.trig_lines(),
        "/* pose of each slot's aligned frame wrt the root (rotation column-major, then position, as body_pose):",
        " * the root's X0, then each segment's in its body's entry of body_pose or in X */",
        f"{{T}} X0[12], *pose[{n + 1}];",
    ]
    if scratch:
        body.append(f"{{T}} X[{scratch}][12]; /* the segments without a body in their frame */")
    if e.floating:
        body += [
            "{",
            *ind(
                [
                    "{T} rb[9], pb[3];",
                    *e.base_pose("rb", "pb"),
                    *(f"X0[{3 * c + a}] = rb[{3 * a + c}];" for c in range(3) for a in range(3)),
                    "X0[9] = pb[0]; X0[10] = pb[1]; X0[11] = pb[2];",
                ]
            ),
            "}",
        ]
    else:
        body.append(" ".join(f"X0[{k}] = {one if k in (0, 4, 8) else zero};" for k in range(12)))
    if scratch == 0:
        home = "body_pose[seg_home[i]]"
    elif scratch == n:
        home = "X[i]"
    else:
        home = "seg_home[i] >= 0 ? body_pose[seg_home[i]] : X[-1 - seg_home[i]]"
    loop = [
        "{T} r[9], p[3];",
        *e.local_pose("r", "p", False),
        "{",
        *ind([f"{{T}} *restrict o = {home};", "const {T} *restrict x = pose[ps];", *_compose_cm("o", "x", "r", "p")]),
        "    pose[s] = o;",
        "}",
    ]
    body += [
        "pose[0] = X0;",
        "/* outward: each joint's transform, composed with its parent's pose */",
        *_outward(e, loop),
    ]
    if rest:
        body += [
            "/* the other bodies: their segment's pose times their constant frame */",
            f"for (k = 0; k < {len(rest)}; k++) {{",
            *ind(
                [
                    "const int b = body_rest[k];",
                    "const {T} *restrict x = pose[body_slot[b]];",
                    *(
                        ["for (i = 0; i < 12; i++) body_pose[b][i] = x[i];"]
                        if all(e.t.bodies[k].identity for k in rest)
                        else ["const {T} *restrict c = body_c[b];", *_compose_cm("body_pose[b]", "x", "c", "(c + 9)")]
                    ),
                ]
            ),
            "}",
        ]
    end_identity = end[1] == [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0]
    body += [
        "/* the end frame */",
        "{",
        *ind(
            ["const {T} *restrict x = pose[end_slot];"]
            + (
                ["for (i = 0; i < 12; i++) frame_pose[i] = x[i];"]
                if end_identity
                else ["const {T} *restrict c = end_c[0];", *_compose_cm("frame_pose", "x", "c", "(c + 9)")]
            )
        ),
        "}",
    ]
    return tables, body


def fvk(e: Emitter) -> tuple[Lines, Lines]:
    n = e.n
    tables = e.segment_tables(False) + e.body_tables(not all(b.identity for b in e.t.bodies))
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} V[{n + 1}][6]; /* twist of each segment, aligned frame */",
        *_root_motion(e, "V[0]", "qd"),
        *_outward(e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False), *_velocity(e)]),
        *_bodies_convert(e, "body_twist", "V"),
    ]
    return tables, body


def fak(e: Emitter) -> tuple[Lines, Lines]:
    n = e.n
    tables = e.segment_tables(False) + e.body_tables(not all(b.identity for b in e.t.bodies))
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} V[{n + 1}][6], A[{n + 1}][6]; /* twist and spatial acceleration of each segment, aligned frame */",
        *_root_motion(e, "V[0]", "qd"),
        *_root_motion(e, "A[0]", "qdd"),
        *_outward(
            e,
            [
                "{T} r[9], p[3];",
                *e.local_pose("r", "p", False),
                "{",
                *ind(_velocity(e)),
                "}",
                *_acceleration(e, True, True),
            ],
        ),
        *_bodies_convert(e, "body_acc", "A"),
    ]
    return tables, body


def _wrench(e: Emitter, inertia: str, slot: str, velocity: bool) -> Lines:
    """F[slot] = I A[slot] (+ V[slot] x* I V[slot]) for the 10-number inertia ``inertia``."""
    lines = [
        f"const {{T}} *restrict in = {inertia}, *restrict acc = A[{slot}];",
        *e.inertia_apply("in", "acc", "na", "fa"),
    ]
    if not velocity:
        lines.append(
            f"F[{slot}][0] = na0; F[{slot}][1] = na1; F[{slot}][2] = na2; "
            f"F[{slot}][3] = fa0; F[{slot}][4] = fa1; F[{slot}][5] = fa2;"
        )
        return ["{", *ind(lines), "}"]
    lines += [
        f"const {{T}} *restrict v = V[{slot}];",
        *e.inertia_apply("in", "v", "nv", "fv"),
        f"F[{slot}][0] = na0 + v[1] * nv2 - v[2] * nv1 + v[4] * fv2 - v[5] * fv1;",
        f"F[{slot}][1] = na1 + v[2] * nv0 - v[0] * nv2 + v[5] * fv0 - v[3] * fv2;",
        f"F[{slot}][2] = na2 + v[0] * nv1 - v[1] * nv0 + v[3] * fv1 - v[4] * fv0;",
        f"F[{slot}][3] = fa0 + v[1] * fv2 - v[2] * fv1;",
        f"F[{slot}][4] = fa1 + v[2] * fv0 - v[0] * fv2;",
        f"F[{slot}][5] = fa2 + v[0] * fv1 - v[1] * fv0;",
    ]
    return ["{", *ind(lines), "}"]


def _gravity_acc(e: Emitter) -> Lines:
    """G[s] = Rᵀ G[ps]: the acceleration -g in segment s's frame (qd = qdd = 0: no angular part, so the
    parent's origin offset does not enter)."""
    return [f"G[s][{k}] = r[{k}] * G[ps][0] + r[{3 + k}] * G[ps][1] + r[{6 + k}] * G[ps][2];" for k in range(3)]


def _gravity_wrench(inertia: str, slot: str) -> Lines:
    """F[slot] = I [0; a] = [h x a; m a] for the 10-number inertia ``inertia`` and a = G[slot]."""
    lines = [
        f"const {{T}} *restrict in = {inertia}, *restrict a = G[{slot}];",
        f"F[{slot}][0] = in[2] * a[2] - in[3] * a[1];",
        f"F[{slot}][1] = in[3] * a[0] - in[1] * a[2];",
        f"F[{slot}][2] = in[1] * a[1] - in[2] * a[0];",
        f"F[{slot}][3] = in[0] * a[0]; F[{slot}][4] = in[0] * a[1]; F[{slot}][5] = in[0] * a[2];",
    ]
    return ["{", *ind(lines), "}"]


def rne(e: Emitter, kind: str, name: str = "") -> tuple[Lines, Lines]:
    """RNE (``kind`` "rne", "rne_fext" or "gravity"), aligned local frames."""
    n, z = e.n, e.lit(0.0)
    g = [e.lit(-v) for v in e.gravity]
    velocity = kind != "gravity"
    tables = e.segment_tables(True) + (e.body_tables() if kind == "rne_fext" else [])
    outward = [
        "{T} *restrict r = R[i], *restrict p = P[i];",
        *e.local_pose("r", "p", False),
        *(["{", *ind(_velocity(e)), "}"] if velocity else []),
        *(_acceleration(e, velocity, velocity) if velocity else _gravity_acc(e)),
        *(_wrench(e, "seg_inertia[i]", "s", velocity) if velocity else _gravity_wrench("seg_inertia[i]", "s")),
    ]
    arrays = (
        f"{{T}} R[{max(1, n)}][9], P[{max(1, n)}][3]; /* each joint's transform: its aligned frame wrt its parent's */"
    )
    state = (
        f"{{T}} V[{n + 1}][6], A[{n + 1}][6], F[{n + 1}][6]; /* twist, acceleration (with -g), wrench; aligned frames */"
        if velocity
        else f"{{T}} G[{n + 1}][3], F[{n + 1}][6]; /* acceleration -g (no angular part when qd = qdd = 0),"
        " wrench; aligned frames */"
    )
    body = [
        "int i;" if kind != "rne_fext" else "int i, k;",
        *e.trig_lines(),
        arrays,
        state,
    ]
    if e.floating:
        body += [
            "/* slot 0: the floating base (its twist and acceleration from qd, qdd; gravity in its frame) */",
            "{",
            *ind(
                [
                    "{T} rb[9], pb[3];",
                    *e.base_pose("rb", "pb"),
                    "(void)pb;",
                    *(_base_twist(e, "V[0]", "qd") if velocity else []),
                    *(_base_twist(e, "A[0]", "qdd") if velocity else []),
                    *(
                        f"A[0][{3 + k}] += rb[{k}] * {g[0]} + rb[{3 + k}] * {g[1]} + rb[{6 + k}] * {g[2]};"
                        if velocity
                        else f"G[0][{k}] = rb[{k}] * {g[0]} + rb[{3 + k}] * {g[1]} + rb[{6 + k}] * {g[2]};"
                        for k in range(3)
                    ),
                ]
            ),
            "}",
            *(_wrench(e, "base_inertia[0]", "0", velocity) if velocity else _gravity_wrench("base_inertia[0]", "0")),
        ]
    else:
        body += [
            *([_zero("V[0]", 6, z)] if velocity else []),
            f"A[0][0] = {z}; A[0][1] = {z}; A[0][2] = {z}; A[0][3] = {g[0]}; A[0][4] = {g[1]}; A[0][5] = {g[2]};"
            if velocity
            else f"G[0][0] = {g[0]}; G[0][1] = {g[1]}; G[0][2] = {g[2]};",
            _zero("F[0]", 6, z) + " /* the root: a sink */",
        ]
    body += [
        "/* outward: transforms, twists, accelerations, the wrench each segment needs */",
        *_outward(e, outward),
    ]
    if kind == "rne_fext":
        body += [
            "/* external wrenches, each from its body's frame to its segment's aligned frame */",
            f"for (k = 0; k < {len(e.t.bodies)}; k++) {{",
            *ind(
                [
                    "const {T} *restrict x = f_ext[k];",
                    "{T} *restrict y = F[body_slot[k]];",
                    "for (i = 0; i < 6; i++) y[i] -= x[i]; /* every body frame is its segment's frame */",
                ]
                if all(b.identity for b in e.t.bodies)
                else [
                    "const {T} *restrict c = body_c[k], *restrict x = f_ext[k];",
                    "{T} *restrict y = F[body_slot[k]];",
                    *[line.replace("+=", "-=") for line in e.add_to_proximal("c", "(c + 9)", "x", "y")],
                ]
            ),
            "}",
        ]
    if e.mimic:
        body.append(f"for (i = 0; i < {e.nv}; i++) tau[i] = {z};")
    body += [
        "/* inward: joint forces, and each wrench carried to the parent */",
        *_inward(
            e,
            [
                *_by_kind(e, [e.force_out("tau", "F[s][2]")], [e.force_out("tau", "F[s][5]")]),
                "{",
                *ind(e.add_to_proximal("R[i]", "P[i]", "F[s]", "F[ps]")),
                "}",
            ],
        ),
    ]
    if e.floating:
        body += [
            "/* the floating base: [force; moment] in its frame */",
            "tau[0] = F[0][3]; tau[1] = F[0][4]; tau[2] = F[0][5]; tau[3] = F[0][0]; tau[4] = F[0][1]; tau[5] = F[0][2];",
        ]
    return tables, body


def _world_outward(e: Emitter, extra: Lines) -> Lines:
    return _outward(
        e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False), "{", *ind(e.world_pose("ps", "s")), "}", *extra]
    )


def _dot6t(i: str) -> str:
    """y . (column ``i`` of FT), with y0 .. y5 declared."""
    return " + ".join(f"y{k} * FT[{k}][{i}]" for k in range(6))


_CRB_ROWS = ("m", "c x", "c y", "c z", "a", "v x", "v y", "v z", "w x", "w y", "w z")


def _crb_table(e: Emitter) -> Lines:
    """``seg_crb[11][n]``: each segment's inertia in principal form
    (:func:`~exsce.codegen.compact.tables.principal_form`), one row per quantity and one column per
    joint, so that the loop over the segments reads contiguous memory (and vectorizes)."""
    cols = [principal_form(s.mass, s.h, s.inertia) for s in e.t.segments]
    out = [
        "/* inertia of each segment (its body and those welded to it) in its aligned frame, in principal form:",
        " * m, centre of mass c, smallest principal moment a about c, the two other principal axes v, w scaled by",
        " * sqrt(moment - a), so I_c = a 1 + v v^T + w w^T; one row per quantity, one column per joint (in",
        " * seg_x0's order) */",
        f"static const {e.T} seg_crb[11][{max(1, len(cols))}] = {{",
    ]
    for k, label in enumerate(_CRB_ROWS):
        out.append(f"    {{{', '.join([e.lit(c[k]) for c in cols] or ['0'])}}}, /* {label} */")
    out.append("};")
    return out


def _crba_outward(e: Emitter) -> Lines:
    """The outward loop: each segment's pose WT and motion subspace ST (root coordinates at the root
    origin), stored by component."""
    z = e.lit(0.0)
    pose = [
        "/* the parent's pose, then this segment's: (R, p) (r, p) */",
        "const {T} " + ", ".join(f"R{k} = WT[{k}][ps]" for k in range(9)) + ";",
        "const {T} p0 = WT[9][ps], p1 = WT[10][ps], p2 = WT[11][ps];",
    ]
    for a in range(3):
        for b in range(3):
            pose.append(
                f"const {{T}} w{3 * a + b} = R{3 * a} * r[{b}] + R{3 * a + 1} * r[{3 + b}] + R{3 * a + 2} * r[{6 + b}];"
            )
    for a in range(3):
        pose.append(f"const {{T}} o{a} = p{a} + R{3 * a} * p[0] + R{3 * a + 1} * p[1] + R{3 * a + 2} * p[2];")
    pose += [" ".join(f"WT[{k}][s] = w{k};" for k in range(9)), "WT[9][s] = o0; WT[10][s] = o1; WT[11][s] = o2;"]
    rev = [
        "ST[0][s] = w2; ST[1][s] = w5; ST[2][s] = w8;",
        "ST[3][s] = o1 * w8 - o2 * w5; ST[4][s] = o2 * w2 - o0 * w8; ST[5][s] = o0 * w5 - o1 * w2;",
    ]
    pri = [f"ST[0][s] = {z}; ST[1][s] = {z}; ST[2][s] = {z};", "ST[3][s] = w2; ST[4][s] = w5; ST[5][s] = w8;"]
    return _outward(
        e,
        [
            "{T} r[9], p[3];",
            *e.local_pose("r", "p", False),
            "{",
            *ind([*pose, *_by_kind(e, rev, pri)]),
            "}",
        ],
    )


def _each_segment(e: Emitter, body: Lines) -> Lines:
    """``body`` in a loop over the joints ``i`` (slot ``s = i + 1``) whose iterations are independent."""
    return [f"for (i = 0; i < {e.n}; i++) {{", "    const int s = i + 1;", *ind(body), "}"]


def _crba_inertias(e: Emitter) -> Lines:
    """IC[.][s] = each segment's inertia in root coordinates about the root origin (independent
    iterations over contiguous rows: the loop vectorizes)."""
    t = [f"seg_crb[{k}][i]" for k in range(11)]
    out = [
        "const {T} " + ", ".join(f"R{k} = WT[{k}][s]" for k in range(9)) + ";",
        "const {T} o0 = WT[9][s], o1 = WT[10][s], o2 = WT[11][s];",
        f"const {{T}} m = {t[0]}, a = {t[4]};",
    ]
    for name, k in (("c", 1), ("v", 5), ("w", 8)):
        for r in range(3):
            base = f"o{r} + " if name == "c" else ""
            out.append(
                f"const {{T}} {name}{r} = {base}R{3 * r} * {t[k]} + R{3 * r + 1} * {t[k + 1]} + R{3 * r + 2} * {t[k + 2]};"
            )
    out += [
        "const {T} h0 = m * c0, h1 = m * c1, h2 = m * c2;",
        "const {T} p0 = h0 * c0, p1 = h1 * c1, p2 = h2 * c2;",
        "IC[0][s] = m; IC[1][s] = h0; IC[2][s] = h1; IC[3][s] = h2;",
        "IC[4][s] = a + p1 + p2 + v0 * v0 + w0 * w0;",
        "IC[5][s] = v0 * v1 + w0 * w1 - h0 * c1;",
        "IC[6][s] = v0 * v2 + w0 * w2 - h0 * c2;",
        "IC[7][s] = a + p0 + p2 + v1 * v1 + w1 * w1;",
        "IC[8][s] = v1 * v2 + w1 * w2 - h1 * c2;",
        "IC[9][s] = a + p0 + p1 + v2 * v2 + w2 * w2;",
    ]
    return _each_segment(e, out)


def _crba_forces(e: Emitter) -> Lines:
    """FT[.][i] = IC_i S_i (independent iterations: the loop vectorizes)."""
    out = [
        "const {T} " + ", ".join(f"I{k} = IC[{k}][s]" for k in range(10)) + ";",
        "const {T} " + ", ".join(f"x{k} = ST[{k}][s]" for k in range(6)) + ";",
        "FT[0][i] = I4 * x0 + I5 * x1 + I6 * x2 + I2 * x5 - I3 * x4;",
        "FT[1][i] = I5 * x0 + I7 * x1 + I8 * x2 + I3 * x3 - I1 * x5;",
        "FT[2][i] = I6 * x0 + I8 * x1 + I9 * x2 + I1 * x4 - I2 * x3;",
        "FT[3][i] = I0 * x3 - I2 * x2 + I3 * x1;",
        "FT[4][i] = I0 * x4 - I3 * x0 + I1 * x2;",
        "FT[5][i] = I0 * x5 - I1 * x1 + I2 * x0;",
    ]
    return _each_segment(e, out)


def _crba_base(e: Emitter) -> Lines:
    """The floating base's 6 rows and columns of M (Pinocchio's order: linear, then angular, in the base
    frame). M does not depend on the base's pose, so the CRBA runs with the base frame as the root frame:
    the 6x6 block is the whole tree's composite inertia IC[.][0] as it stands, and joint i's 6 entries
    are F_i's force and moment (every joint is in the base's subtree)."""
    n = e.n
    gi = "seg_g[i] * " if e.mimic else ""
    col = e.vindex()
    acc = "+=" if e.mimic else "="
    block = [
        "const {T} " + ", ".join(f"I{k} = IC[{k}][0]" for k in range(10)) + ";",
        "/* [m 1, [h]x^T; [h]x, I] (M is 0 already) */",
        "M[0][0] = I0; M[0][4] = I3; M[0][5] = -I2;",
        "M[1][1] = I0; M[1][3] = -I3; M[1][5] = I1;",
        "M[2][2] = I0; M[2][3] = I2; M[2][4] = -I1;",
        "M[3][1] = -I3; M[3][2] = I2; M[4][0] = I3; M[4][2] = -I1; M[5][0] = -I2; M[5][1] = I1;",
        "M[3][3] = I4; M[3][4] = M[4][3] = I5; M[3][5] = M[5][3] = I6;",
        "M[4][4] = I7; M[4][5] = M[5][4] = I8; M[5][5] = I9;",
        "/* each joint: S_base^T F_i = [force; moment] of F_i */",
        f"for (i = 0; i < {n}; i++) {{",
        *ind(
            [
                "const {T} " + ", ".join(f"b{k} = {gi}FT[{(k + 3) % 6}][i]" for k in range(6)) + ";",
                *(f"M[{col}][{k}] {acc} b{k}; M[{k}][{col}] {acc} b{k};" for k in range(6)),
            ]
        ),
        "}",
    ]
    return ["/* the floating base: its 6 rows and columns */", "{", *ind(block), "}"]


def _crba_tables(e: Emitter) -> Lines:
    """The tables only the CRBA reads (besides seg_parent, seg_x0, the mimic and kind tables and the
    base's inertia): ``seg_crb`` and ``seg_last``."""
    return _crb_table(e) + e._int_table(
        "seg_last", e.t.last_descendants(), "the last segment of each one's subtree (depth-first: i .. seg_last[i])"
    )


def crba(e: Emitter) -> tuple[Lines, Lines]:
    """Composite-rigid-body algorithm in root coordinates (a floating base's frame as the root), the
    per-segment quantities stored by component (``X[k][slot]``) so that the independent loops (the
    inertias, F = IC S, the rows of M) read contiguous memory and vectorize."""
    n = e.n
    nv = e.nv
    tables = e.segment_tables(False, base=False) + e.base_tables(True, placement=False) + _crba_tables(e)
    z, one = e.lit(0.0), e.lit(1.0)
    root = "base" if e.floating else "root"
    body = [
        "int i, j;",
        *e.trig_lines(),
        f"{{T}} WT[12][{n + 1}]; /* pose of each slot's aligned frame wrt the {root}, by component: rotation"
        " (row-major) 0..8, position 9..11 */",
        f"{{T}} ST[6][{n + 1}]; /* motion subspace of each joint, {root} coordinates at its origin, by component */",
        f"{{T}} IC[10][{n + 1}]; /* inertias, then composite inertias, {root} coordinates, by component: m, h (3),"
        " I (xx xy xz yy yz zz) */",
        f"{{T}} FT[6][{max(1, n)}]; /* F = IC S of each joint, by component */",
    ]
    if e.floating:
        body.append("/* M does not depend on the floating base's pose: the base frame is the root frame here */")
    body += [
        " ".join(f"WT[{k}][0] = {one if k in (0, 4, 8) else z};" for k in range(12)),
        " ".join(f"IC[{k}][0] = {f'base_inertia[0][{k}]' if e.floating else z};" for k in range(10)),
        "/* outward: poses and motion subspaces */",
        *_crba_outward(e),
        f"/* each segment's inertia in {root} coordinates: with c' = o + R c, h = m c',",
        " * I = (a + h . c') 1 - h c'^T + (R v)(R v)^T + (R w)(R w)^T */",
        *_crba_inertias(e),
        "/* inward: composite inertias IC_parent += IC */",
        *_inward(e, ["for (j = 0; j < 10; j++) IC[j][ps] += IC[j][s];"]),
        "/* F = IC S of each joint */",
        *_crba_forces(e),
    ]
    y = ["const {T} " + ", ".join(f"y{k} = ST[{k}][j + 1]" for k in range(6)) + ";"]
    if e.mimic:
        body += [
            f"for (i = 0; i < {nv}; i++) for (j = 0; j < {nv}; j++) M[i][j] = {z};",
            "/* M = G^T M_full G: M_full[i][j] = S_j . F_i for i in the subtree of j, added at the coordinates */",
            f"for (j = 0; j < {n}; j++) {{",
            *ind(
                [
                    *y,
                    "const int last = seg_last[j], vj = seg_v[j];",
                    "const {T} gj = seg_g[j];",
                    f"M[vj][vj] += gj * gj * ({_dot6t('j')});",
                    "for (i = j + 1; i <= last; i++) {",
                    f"    const {{T}} mij = seg_g[i] * gj * ({_dot6t('i')});",
                    "    M[seg_v[i]][vj] += mij;",
                    "    M[vj][seg_v[i]] += mij;",
                    "}",
                ]
            ),
            "}",
        ]
    else:
        off = 6 if e.floating else 0
        row = f"M[j + {off}] + {off}" if off else "M[j]"
        body += [
            "/* M = 0, then row j: S_j . F_i for i in j's subtree j .. seg_last[j], and column j by symmetry */",
            f"for (i = 0; i < {nv}; i++) for (j = 0; j < {nv}; j++) M[i][j] = {z};",
            f"for (j = 0; j < {n}; j++) {{",
            *ind(
                [
                    *y,
                    "const int last = seg_last[j];",
                    f"{{T}} *restrict row = {row};",
                    f"for (i = j; i <= last; i++) row[i] = {_dot6t('i')};",
                    f"for (i = j + 1; i <= last; i++) M[i + {off}][j + {off}] = row[i];",
                ]
            ),
            "}",
        ]
    if e.floating:
        body += _crba_base(e)
    return tables, body


def jacobian(e: Emitter, end: tuple[int, list[float]], end_name: str) -> tuple[Lines, Lines, list[int]]:
    """The Jacobian's support entry point (exsce.codegen.jacobian_entry): the tables, the body that
    writes only the columns of the end frame's support, and those columns."""
    n, z = e.n, e.lit(0.0)
    slot = end[0]
    chain = e.t.ancestors(slot - 1)
    columns = sorted({e.t.segments[s].v for s in chain} | (set(range(6)) if e.floating else set()))
    if not chain and not e.floating:  # the end frame is welded to the root
        return [], ["(void)J; /* the end frame does not move: no column to write */"], columns
    tables = (e.segment_tables(False) if chain else e.base_tables(False)) + _end_table(e, end, end_name)
    if chain:
        tables += e._int_table("chain", chain, "the segments that move the end frame, root first")
    body = [
        "int i, k;" if chain else "int k;",
        *((e.trig_lines() if len(chain) == n else e.chain_trig_lines(len(chain))) if chain else []),
        f"{{T}} W[{n + 1}][9], Wp[{n + 1}][3]; /* pose of each segment's aligned frame wrt the root */",
        *e.world_root(),
    ]
    if e.mimic and chain:  # the chain's columns add up (J = J_full G): cleared first
        clear = " ".join(f"J[{r}][seg_v[chain[k]]] = {z};" for r in range(6))
        body.append(f"for (k = 0; k < {len(chain)}; k++) {{ {clear} }}")
    loop = [
        "const int s = chain[k] + 1, ps = seg_parent[chain[k]];",
        "i = chain[k];",
        "{T} r[9], p[3];",
        *e.local_pose("r", "p", False),
        "{",
        *ind(e.world_pose("ps", "s")),
        "}",
    ]

    def put(row: int, value: str) -> str:
        if e.mimic:
            return f"J[{row}][seg_v[i]] += seg_g[i] * ({value});"
        return f"J[{row}][{e.vindex()}] = {value};"

    col_rev = [
        "const {T} d0 = pe0 - Wp[s][0], d1 = pe1 - Wp[s][1], d2 = pe2 - Wp[s][2];",
        put(0, "W[s][2]"),
        put(1, "W[s][5]"),
        put(2, "W[s][8]"),
        put(3, "W[s][5] * d2 - W[s][8] * d1"),
        put(4, "W[s][8] * d0 - W[s][2] * d2"),
        put(5, "W[s][2] * d1 - W[s][5] * d0"),
    ]
    col_pri = [put(0, z), put(1, z), put(2, z), put(3, "W[s][2]"), put(4, "W[s][5]"), put(5, "W[s][8]")]
    inner = [
        "/* the end frame's origin; then one column per joint of the chain */",
        "const {T} *restrict c = end_c[0], *restrict R = W[end_slot], *restrict o = Wp[end_slot];",
        "const {T} pe0 = o[0] + R[0] * c[9] + R[1] * c[10] + R[2] * c[11];",
        "const {T} pe1 = o[1] + R[3] * c[9] + R[4] * c[10] + R[5] * c[11];",
        "const {T} pe2 = o[2] + R[6] * c[9] + R[7] * c[10] + R[8] * c[11];",
        "(void)pe0; (void)pe1; (void)pe2; /* unused when every joint is prismatic */",
    ]
    if chain:
        body += ["/* world poses along the chain */", f"for (k = 0; k < {len(chain)}; k++) {{", *ind(loop), "}"]
        inner += [
            f"for (k = 0; k < {len(chain)}; k++) {{",
            *ind(["const int s = chain[k] + 1;", "i = chain[k];", *_by_kind(e, col_rev, col_pri)]),
            "}",
        ]
    if e.floating:
        inner += [
            "/* the floating base: linear (base axes), then angular columns */",
            "for (k = 0; k < 3; k++) {",
            "    const {T} ax = W[0][k], ay = W[0][3 + k], az = W[0][6 + k];",
            "    const {T} d0 = pe0 - Wp[0][0], d1 = pe1 - Wp[0][1], d2 = pe2 - Wp[0][2];",
            f"    J[0][k] = {z}; J[1][k] = {z}; J[2][k] = {z}; J[3][k] = ax; J[4][k] = ay; J[5][k] = az;",
            "    J[0][3 + k] = ax; J[1][3 + k] = ay; J[2][3 + k] = az;",
            "    J[3][3 + k] = ay * d2 - az * d1; J[4][3 + k] = az * d0 - ax * d2; J[5][3 + k] = ax * d1 - ay * d0;",
            "}",
        ]
    body += ["{", *ind(inner), "}"]
    return tables, body, columns


def aba(e: Emitter) -> tuple[Lines, Lines]:
    """Articulated-body algorithm in root coordinates (Pinocchio's world convention)."""
    n, z = e.n, e.lit(0.0)
    g = [e.lit(-v) for v in e.gravity]
    tables = e.segment_tables(True)
    six = [
        "/* IA = the 6x6 spatial inertia [I, [h]x; [h]x^T, m 1] (row-major), pA = v x* I v */",
        "{T} *restrict ia = IA[SLOT];",
        "const {T} m = I[0], h0 = I[1], h1 = I[2], h2 = I[3];",
        "ia[0] = I[4]; ia[1] = I[5]; ia[2] = I[6]; ia[6] = I[5]; ia[7] = I[7]; ia[8] = I[8];",
        "ia[12] = I[6]; ia[13] = I[8]; ia[14] = I[9];",
        f"ia[3] = {z}; ia[4] = -h2; ia[5] = h1; ia[9] = h2; ia[10] = {z}; ia[11] = -h0;",
        f"ia[15] = -h1; ia[16] = h0; ia[17] = {z};",
        f"ia[18] = {z}; ia[19] = h2; ia[20] = -h1; ia[24] = -h2; ia[25] = {z}; ia[26] = h0;",
        f"ia[30] = h1; ia[31] = -h0; ia[32] = {z};",
        f"ia[21] = m; ia[22] = {z}; ia[23] = {z}; ia[27] = {z}; ia[28] = m; ia[29] = {z};",
        f"ia[33] = {z}; ia[34] = {z}; ia[35] = m;",
        *e.inertia_apply("I", "v", "nv", "fv"),
        "PA[SLOT][0] = v[1] * nv2 - v[2] * nv1 + v[4] * fv2 - v[5] * fv1;",
        "PA[SLOT][1] = v[2] * nv0 - v[0] * nv2 + v[5] * fv0 - v[3] * fv2;",
        "PA[SLOT][2] = v[0] * nv1 - v[1] * nv0 + v[3] * fv1 - v[4] * fv0;",
        "PA[SLOT][3] = v[1] * fv2 - v[2] * fv1;",
        "PA[SLOT][4] = v[2] * fv0 - v[0] * fv2;",
        "PA[SLOT][5] = v[0] * fv1 - v[1] * fv0;",
    ]
    outward1 = [
        *e.motion_subspace(),
        "{",
        *ind(
            [
                "/* twist, and the bias acceleration c = v x S qd */",
                "{T} *restrict v = V[s], *restrict x = S[s];",
                f"const {{T}} qdi = {e.vexpr('qd')};",
                "const {T} a0 = x[0] * qdi, a1 = x[1] * qdi, a2 = x[2] * qdi;",
                "const {T} b0 = x[3] * qdi, b1 = x[4] * qdi, b2 = x[5] * qdi;",
                "v[0] = V[ps][0] + a0; v[1] = V[ps][1] + a1; v[2] = V[ps][2] + a2;",
                "v[3] = V[ps][3] + b0; v[4] = V[ps][4] + b1; v[5] = V[ps][5] + b2;",
                "C[s][0] = v[1] * a2 - v[2] * a1; C[s][1] = v[2] * a0 - v[0] * a2; C[s][2] = v[0] * a1 - v[1] * a0;",
                "C[s][3] = v[1] * b2 - v[2] * b1 + v[4] * a2 - v[5] * a1;",
                "C[s][4] = v[2] * b0 - v[0] * b2 + v[5] * a0 - v[3] * a2;",
                "C[s][5] = v[0] * b1 - v[1] * b0 + v[3] * a1 - v[4] * a0;",
                "{",
                *ind(["{T} I[10];", "{", *ind(e.world_inertia("I")), "}", *(x.replace("SLOT", "s") for x in six)]),
                "}",
            ]
        ),
        "}",
    ]
    inward = [
        "const {T} *restrict ia = IA[s], *restrict x = S[s], *restrict c = C[s], *restrict pa = PA[s];",
        "{T} *restrict u = U[s];",
        "{T} iac[6], uc = 0, ux = 0, d = 0, w;",
        "for (k = 0; k < 6; k++) {",
        "    u[k] = ia[6 * k] * x[0] + ia[6 * k + 1] * x[1] + ia[6 * k + 2] * x[2]",
        "           + ia[6 * k + 3] * x[3] + ia[6 * k + 4] * x[4] + ia[6 * k + 5] * x[5];",
        "    iac[k] = ia[6 * k] * c[0] + ia[6 * k + 1] * c[1] + ia[6 * k + 2] * c[2]",
        "             + ia[6 * k + 3] * c[3] + ia[6 * k + 4] * c[4] + ia[6 * k + 5] * c[5];",
        "    d += x[k] * u[k];",
        "    ux += x[k] * pa[k];",
        "    uc += u[k] * c[k];",
        "}",
        "Dinv[s] = 1 / d;",
        f"Uu[s] = tau[{e.vindex()}] - ux;",
        "w = Dinv[s] * (Uu[s] - uc);",
        "for (k = 0; k < 6; k++) {",
        "    const {T} uk = u[k] * Dinv[s];",
        "    for (c2 = 0; c2 < 6; c2++) IA[ps][6 * k + c2] += ia[6 * k + c2] - uk * u[c2];",
        "    PA[ps][k] += pa[k] + iac[k] + u[k] * w;",
        "}",
    ]
    outward2 = [
        "const {T} *restrict x = S[s], *restrict u = U[s];",
        "{T} *restrict a = A[s], qa;",
        "for (k = 0; k < 6; k++) a[k] = A[ps][k] + C[s][k];",
        "qa = (Uu[s] - (u[0] * a[0] + u[1] * a[1] + u[2] * a[2] + u[3] * a[3] + u[4] * a[4] + u[5] * a[5])) * Dinv[s];",
        f"qdd[{e.vindex()}] = qa;",
        "for (k = 0; k < 6; k++) a[k] += x[k] * qa;",
    ]
    body = [
        "int i, k, c2;",
        *e.trig_lines(),
        f"{{T}} W[{n + 1}][9], Wp[{n + 1}][3]; /* pose of each segment's aligned frame wrt the root */",
        f"{{T}} S[{n + 1}][6], V[{n + 1}][6], C[{n + 1}][6], A[{n + 1}][6]; /* root coordinates, root origin */",
        f"{{T}} IA[{n + 1}][36], PA[{n + 1}][6]; /* articulated inertias and bias wrenches */",
        f"{{T}} U[{n + 1}][6], Dinv[{n + 1}], Uu[{n + 1}]; /* U = IA S, 1 / (S^T U), u = tau - S^T pA */",
        *e.world_root(),
        *(
            _aba_base_init(e, six)
            if e.floating
            else [
                _zero("V[0]", 6, z),
                f"for (k = 0; k < 36; k++) IA[0][k] = {z};",
                _zero("PA[0]", 6, z),
                f"A[0][0] = {z}; A[0][1] = {z}; A[0][2] = {z}; A[0][3] = {g[0]}; A[0][4] = {g[1]}; A[0][5] = {g[2]};",
            ]
        ),
        "/* pass 1 (outward): world poses, S, twists, bias accelerations, rigid-body inertias */",
        *_world_outward(e, outward1),
        "/* pass 2 (inward): project each articulated inertia through its joint into the parent */",
        *_inward(e, inward),
        *(_aba_base_solve(e) if e.floating else []),
        "/* pass 3 (outward): accelerations */",
        *_outward(e, outward2),
    ]
    return tables, body


def _aba_base_init(e: Emitter, six: Lines) -> Lines:
    """Slot 0 = the floating base: its twist in root coordinates, its rigid-body inertia and bias."""
    z = e.lit(0.0)
    return [
        "{",
        *ind(
            [
                "/* the base twist (base frame, from qd) in root coordinates at the root origin */",
                "const {T} *restrict rb = W[0], *restrict pb = Wp[0];",
                "{T} *restrict v = V[0];",
                *(
                    f"v[{k}] = rb[{3 * k}] * qd[3] + rb[{3 * k + 1}] * qd[4] + rb[{3 * k + 2}] * qd[5];"
                    for k in range(3)
                ),
                *(
                    f"v[{3 + k}] = rb[{3 * k}] * qd[0] + rb[{3 * k + 1}] * qd[1] + rb[{3 * k + 2}] * qd[2];"
                    for k in range(3)
                ),
                "v[3] += pb[1] * v[2] - pb[2] * v[1]; v[4] += pb[2] * v[0] - pb[0] * v[2]; v[5] += pb[0] * v[1] - pb[1] * v[0];",
                _zero("C[0]", 6, z),
                "{",
                *ind(
                    [
                        "{T} I[10];",
                        "{",
                        *ind(e.world_inertia("I", "base_inertia[0]", "0")),
                        "}",
                        *(x.replace("SLOT", "0") for x in six),
                    ]
                ),
                "}",
            ]
        ),
        "}",
    ]


def _aba_base_solve(e: Emitter) -> Lines:
    """a_0 = IA_0^-1 (X* tau_base - pA_0) by a 6x6 LDL^T (IA_0 symmetric positive definite), then the base's qdd."""
    g = [e.lit(v) for v in e.gravity]
    return [
        "/* the floating base: IA_0 a_0 = (its joint force in root coordinates) - pA_0, solved by LDL^T */",
        "{",
        *ind(
            [
                "const {T} *restrict R = W[0], *restrict o = Wp[0];",
                "{T} L[6][6], b[6], d[6], t0, t1, t2;",
                "int j, m;",
                *(
                    f"b[{3 + k}] = R[{3 * k}] * tau[0] + R[{3 * k + 1}] * tau[1] + R[{3 * k + 2}] * tau[2];"
                    for k in range(3)
                ),
                *(
                    f"b[{k}] = R[{3 * k}] * tau[3] + R[{3 * k + 1}] * tau[4] + R[{3 * k + 2}] * tau[5];"
                    for k in range(3)
                ),
                "b[0] += o[1] * b[5] - o[2] * b[4]; b[1] += o[2] * b[3] - o[0] * b[5]; b[2] += o[0] * b[4] - o[1] * b[3];",
                "for (k = 0; k < 6; k++) b[k] -= PA[0][k];",
                "for (j = 0; j < 6; j++) {",
                "    {T} dj = IA[0][6 * j + j];",
                "    for (m = 0; m < j; m++) dj -= L[j][m] * L[j][m] * d[m];",
                "    d[j] = dj;",
                "    for (k = j + 1; k < 6; k++) {",
                "        {T} x = IA[0][6 * k + j];",
                "        for (m = 0; m < j; m++) x -= L[k][m] * L[j][m] * d[m];",
                "        L[k][j] = x / dj;",
                "    }",
                "}",
                "for (k = 0; k < 6; k++) for (m = 0; m < k; m++) b[k] -= L[k][m] * b[m];",
                "for (k = 0; k < 6; k++) b[k] /= d[k];",
                "for (k = 5; k >= 0; k--) for (m = k + 1; m < 6; m++) b[k] -= L[m][k] * b[m];",
                "for (k = 0; k < 6; k++) A[0][k] = b[k];",
                "/* qdd of the base: (a_0 + [0; g]) in the base frame, [linear; angular] */",
                f"b[3] += {g[0]}; b[4] += {g[1]}; b[5] += {g[2]};",
                "t0 = b[3] + b[1] * o[2] - b[2] * o[1];",
                "t1 = b[4] + b[2] * o[0] - b[0] * o[2];",
                "t2 = b[5] + b[0] * o[1] - b[1] * o[0];",
                *(f"qdd[{3 + k}] = R[{k}] * b[0] + R[{3 + k}] * b[1] + R[{6 + k}] * b[2];" for k in range(3)),
                *(f"qdd[{k}] = R[{k}] * t0 + R[{3 + k}] * t1 + R[{6 + k}] * t2;" for k in range(3)),
            ]
        ),
        "}",
    ]


def aba_constrained(e: Emitter, nq: int) -> tuple[Lines, Lines, Lines]:
    """ABA of a model with mimic joints: M(q) qdd = tau - h(q, qd) in the reduced coordinates, with
    ``M`` (the CRBA below, ``M = Gᵀ M_full G``) and ``h`` (the RNE below with qdd = 0, ``Gᵀ h_full``)
    solved by an LDLᵀ factorization (M symmetric positive definite). Returns (tables, helper functions,
    body)."""
    nv, z = e.nv, e.lit(0.0)
    _, body_m = crba(e)
    tab_h, body_h = rne(e, "rne")
    T = "{T}"
    helpers = [
        f"/* the joint-space mass matrix (as {e.T} crba) */",
        f"static void mass_matrix(const {T} q[restrict static {nq}], {T} M[restrict static {nv}][{nv}])",
        "{",
        *ind(body_m),
        "}",
        "",
        "/* the bias forces h(q, qd) = RNE(q, qd, 0) */",
        f"static void bias_forces(const {T} q[restrict static {nq}], const {T} qd[restrict static {nv}],",
        f"                        const {T} qdd[restrict static {nv}], {T} tau[restrict static {nv}])",
        "{",
        *ind(body_h),
        "}",
    ]
    body = [
        "int i, j, k;",
        f"{T} M[{nv}][{nv}], h[{nv}], zero[{nv}], d[{nv}];",
        f"for (i = 0; i < {nv}; i++) zero[i] = {z};",
        "mass_matrix(q, M);",
        "bias_forces(q, qd, zero, h);",
        f"for (i = 0; i < {nv}; i++) qdd[i] = tau[i] - h[i];",
        "/* M = L D L^T in place (L below the diagonal), then L D L^T qdd = tau - h */",
        f"for (j = 0; j < {nv}; j++) {{",
        "    for (k = 0; k < j; k++) M[j][j] -= M[j][k] * M[j][k] * d[k];",
        "    d[j] = M[j][j];",
        f"    for (i = j + 1; i < {nv}; i++) {{",
        "        for (k = 0; k < j; k++) M[i][j] -= M[i][k] * M[j][k] * d[k];",
        "        M[i][j] /= d[j];",
        "    }",
        "}",
        f"for (i = 0; i < {nv}; i++) for (k = 0; k < i; k++) qdd[i] -= M[i][k] * qdd[k];",
        f"for (i = 0; i < {nv}; i++) qdd[i] /= d[i];",
        f"for (i = {nv} - 1; i >= 0; i--) for (k = i + 1; k < {nv}; k++) qdd[i] -= M[k][i] * qdd[k];",
    ]
    return tab_h + _crba_tables(e), helpers, body
