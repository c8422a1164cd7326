"""One builder per built-in solver: the tables it reads and the body of its C function."""

from __future__ import annotations

from exsce.codegen.compact.emitter import Emitter, ind
from exsce.codegen.compact.tables import PRISMATIC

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


def _pose_out(out: str, rw: str, pw: str, c: str) -> Lines:
    """out[12] (rotation column-major, then position) = (rw, pw) · c (c: rotation rows, position)."""
    lines = []
    for col in range(3):
        for row in range(3):
            lines.append(
                f"{out}[{3 * col + row}] = {rw}[{3 * row}] * {c}[{col}] + {rw}[{3 * row + 1}] * {c}[{3 + col}]"
                f" + {rw}[{3 * row + 2}] * {c}[{6 + col}];"
            )
    for a in range(3):
        lines.append(
            f"{out}[{9 + a}] = {pw}[{a}] + {rw}[{3 * a}] * {c}[9] + {rw}[{3 * a + 1}] * {c}[10] + {rw}[{3 * a + 2}] * {c}[11];"
        )
    return lines


def _end_table(e: Emitter, end: tuple[int, list[float]], name: str) -> Lines:
    slot, c = end
    return e._table("end_c", [c], [name], "pose of the end frame in its segment's aligned frame") + [
        f"static const int end_slot = {slot}; /* slot of the end frame's segment (0: the root) */"
    ]


def _bodies_convert(e: Emitter, port: str, src: str) -> Lines:
    """port[k] = the motion vector src[slot] expressed in body k's frame (all bodies)."""
    if all(b.identity for b in e.t.bodies):
        return [f"for (k = 0; k < {len(e.t.bodies)}; k++) {{", f"    for (i = 0; i < 6; i++) {port}[k][i] = {src}[body_slot[k]][i];", "}"]
    conv = [
        "const {T} *restrict c = body_c[k], *restrict x = " + src + "[body_slot[k]];",
        *e.to_distal("c", "(c + 9)", "x", f"{port}[k]"),
    ]
    return [f"for (k = 0; k < {len(e.t.bodies)}; k++) {{", *ind(conv), "}"]


def _velocity(e: Emitter, qd: str = "qd") -> Lines:
    """V[s] = X⁻¹ V[ps] + S qd (inside the outward loop, after the local pose r, p)."""
    return [
        *e.to_distal("r", "p", "V[ps]", "V[s]"),
        *_by_kind(e, [f"V[s][2] += {qd}[i];"], [f"V[s][5] += {qd}[i];"]),
    ]


def _acceleration(e: Emitter, velocity: bool, qdd: bool) -> Lines:
    """A[s] = X⁻¹ A[ps] (+ S qdd) (+ V[s] × S qd), inside the outward loop (the to_distal temporaries t0..t2
    are scoped in a block)."""
    rev, pri = [], []
    if qdd:
        rev.append("A[s][2] += qdd[i];")
        pri.append("A[s][5] += qdd[i];")
    if velocity:
        rev += ["A[s][0] += V[s][1] * qd[i]; A[s][1] -= V[s][0] * qd[i];",
                "A[s][3] += V[s][4] * qd[i]; A[s][4] -= V[s][3] * qd[i];"]
        pri += ["A[s][3] += V[s][1] * qd[i]; A[s][4] -= V[s][0] * qd[i];"]
    return ["{", *ind(e.to_distal("r", "p", "A[ps]", "A[s]")), "}", *(_by_kind(e, rev, pri) if rev else [])]


def _bodies_pose(e: Emitter) -> Lines:
    """body_pose[k] of every body from its segment's world pose (times its constant frame unless every
    body frame is its segment's frame)."""
    nb = len(e.t.bodies)
    if not all(b.identity for b in e.t.bodies):
        return [
            "/* every body: its segment's pose times its constant frame */",
            f"for (k = 0; k < {nb}; k++) {{",
            *ind(_pose_out("body_pose[k]", "W[body_slot[k]]", "Wp[body_slot[k]]", "body_c[k]")),
            "}",
        ]
    copy = [f"body_pose[k][{3 * c + r}] = w[{3 * r + c}];" for c in range(3) for r in range(3)]
    copy += [f"body_pose[k][{9 + a}] = o[{a}];" for a in range(3)]
    return [
        "/* every body: its segment's pose (each body frame is its segment's frame) */",
        f"for (k = 0; k < {nb}; k++) {{",
        "    const {T} *restrict w = W[body_slot[k]], *restrict o = Wp[body_slot[k]];",
        *ind(copy),
        "}",
    ]


# -- the solvers ----------------------------------------------------------------------------------
def fpk(e: Emitter, end: tuple[int, list[float]], end_name: str) -> tuple[Lines, Lines]:
    n = e.n
    tables = e.segment_tables(False) + e.body_tables(not all(b.identity for b in e.t.bodies))
    tables += _end_table(e, end, end_name)
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} W[{n + 1}][9], Wp[{n + 1}][3]; /* pose of each segment's aligned frame wrt the root */",
        *e.world_root(),
        "/* outward: each joint's transform, composed with its parent's world pose */",
        *_outward(e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False)[0:], *e.world_pose("ps", "s")]),
        *_bodies_pose(e),
        *_pose_out("frame_pose", "W[end_slot]", "Wp[end_slot]", "end_c[0]"),
    ]
    return tables, body


def fvk(e: Emitter) -> tuple[Lines, Lines]:
    n, z = e.n, e.lit(0.0)
    tables = e.segment_tables(False) + e.body_tables(not all(b.identity for b in e.t.bodies))
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} V[{n + 1}][6]; /* twist of each segment, aligned frame */",
        _zero("V[0]", 6, z),
        *_outward(e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False), *_velocity(e)]),
        *_bodies_convert(e, "body_twist", "V"),
    ]
    return tables, body


def fak(e: Emitter) -> tuple[Lines, Lines]:
    n, z = e.n, e.lit(0.0)
    tables = e.segment_tables(False) + e.body_tables(not all(b.identity for b in e.t.bodies))
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} V[{n + 1}][6], A[{n + 1}][6]; /* twist and spatial acceleration of each segment, aligned frame */",
        _zero("V[0]", 6, z),
        _zero("A[0]", 6, z),
        *_outward(
            e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False), "{", *ind(_velocity(e)), "}", *_acceleration(e, True, True)]
        ),
        *_bodies_convert(e, "body_acc", "A"),
    ]
    return tables, body


def rne(e: Emitter, kind: str) -> tuple[Lines, Lines]:
    """RNE (``kind`` "rne", "rne_fext" or "gravity"), aligned local frames."""
    n, z = e.n, e.lit(0.0)
    g = [e.lit(-v) for v in e.gravity]
    velocity = kind != "gravity"
    tables = e.segment_tables(True) + (e.body_tables() if kind == "rne_fext" else [])
    wrench = [
        "{",
        *ind(
            [
                "const {T} *restrict in = seg_inertia[i];",
                *e.inertia_apply("in", "A[s]", "na", "fa"),
                *(
                    [
                        *e.inertia_apply("in", "V[s]", "nv", "fv"),
                        "const {T} *restrict v = V[s];",
                        "F[s][0] = na0 + v[1] * nv2 - v[2] * nv1 + v[4] * fv2 - v[5] * fv1;",
                        "F[s][1] = na1 + v[2] * nv0 - v[0] * nv2 + v[5] * fv0 - v[3] * fv2;",
                        "F[s][2] = na2 + v[0] * nv1 - v[1] * nv0 + v[3] * fv1 - v[4] * fv0;",
                        "F[s][3] = fa0 + v[1] * fv2 - v[2] * fv1;",
                        "F[s][4] = fa1 + v[2] * fv0 - v[0] * fv2;",
                        "F[s][5] = fa2 + v[0] * fv1 - v[1] * fv0;",
                    ]
                    if velocity
                    else ["F[s][0] = na0; F[s][1] = na1; F[s][2] = na2; F[s][3] = fa0; F[s][4] = fa1; F[s][5] = fa2;"]
                ),
            ]
        ),
        "}",
    ]
    outward = [
        "{T} *restrict r = R[i], *restrict p = P[i];",
        *e.local_pose("r", "p", False),
        *(["{", *ind(_velocity(e)), "}"] if velocity else []),
        *_acceleration(e, velocity, velocity),
        *wrench,
    ]
    arrays = f"{{T}} R[{n}][9], P[{n}][3]; /* each joint's transform: its aligned frame wrt its parent's */"
    state = (
        f"{{T}} V[{n + 1}][6], A[{n + 1}][6], F[{n + 1}][6]; /* twist, acceleration (with -g), wrench; aligned frames */"
        if velocity
        else f"{{T}} A[{n + 1}][6], F[{n + 1}][6]; /* acceleration (-g), wrench; aligned frames */"
    )
    body = [
        "int i;" if kind != "rne_fext" else "int i, k;",
        *e.trig_lines(),
        arrays,
        state,
        *([_zero("V[0]", 6, z)] if velocity else []),
        f"A[0][0] = {z}; A[0][1] = {z}; A[0][2] = {z}; A[0][3] = {g[0]}; A[0][4] = {g[1]}; A[0][5] = {g[2]};",
        _zero("F[0]", 6, z) + " /* the root: a sink */",
        "/* outward: transforms, twists, accelerations, the wrench each segment needs */",
        *_outward(e, outward),
    ]
    if kind == "rne_fext":
        body += [
            "/* external wrenches, each from its body's frame to its segment's aligned frame */",
            f"for (k = 0; k < {len(e.t.bodies)}; k++) {{",
            *ind(
                [
                    "const {T} *restrict c = body_c[k], *restrict x = f_ext[k];",
                    "{T} *restrict y = F[body_slot[k]];",
                    *[line.replace("+=", "-=").replace("-= n", "-= n") for line in e.add_to_proximal("c", "(c + 9)", "x", "y")],
                ]
            ),
            "}",
        ]
    body += [
        "/* inward: joint forces, and each wrench carried to the parent */",
        *_inward(
            e,
            [
                *_by_kind(e, ["tau[i] = F[s][2];"], ["tau[i] = F[s][5];"]),
                "{",
                *ind(e.add_to_proximal("R[i]", "P[i]", "F[s]", "F[ps]")),
                "}",
            ],
        ),
    ]
    return tables, body


def _world_outward(e: Emitter, extra: Lines) -> Lines:
    return _outward(e, ["{T} r[9], p[3];", *e.local_pose("r", "p", False), "{", *ind(e.world_pose("ps", "s")), "}", *extra])


def crba(e: Emitter) -> tuple[Lines, Lines]:
    n = e.n
    tables = e.segment_tables(True)
    tables += e._int_table(
        "seg_last", e.t.last_descendants(), "the last segment of each one's subtree (depth-first: i .. seg_last[i])"
    )
    ic_world = ["{", *ind(e.world_inertia("IC[s]")), "}"]
    z = e.lit(0.0)
    body = [
        "int i, j;",
        *e.trig_lines(),
        f"{{T}} W[{n + 1}][9], Wp[{n + 1}][3]; /* pose of each segment's aligned frame wrt the root */",
        f"{{T}} S[{n + 1}][6]; /* each joint's motion subspace, root coordinates at the root origin */",
        f"{{T}} IC[{n + 1}][10]; /* composite inertias, root coordinates: m, h (3), I (xx xy xz yy yz zz) */",
        f"{{T}} F[{n}][6]; /* F = IC S of each joint */",
        *e.world_root(),
        _zero("IC[0]", 10, z),
        "/* outward: world poses, motion subspaces, inertias in root coordinates */",
        *_world_outward(e, [*e.motion_subspace(), *ic_world]),
        "/* inward: composite inertias (IC_parent += IC) and F = IC S */",
        *_inward(
            e,
            [
                "const {T} *restrict I = IC[s], *restrict x = S[s];",
                *e.inertia_apply("I", "x", "n", "f"),
                "F[i][0] = n0; F[i][1] = n1; F[i][2] = n2; F[i][3] = f0; F[i][4] = f1; F[i][5] = f2;",
                "for (j = 0; j < 10; j++) IC[ps][j] += I[j];",
            ],
        ),
        "/* M[i][j] = M[j][i] = S_j . F_i for i in the subtree of j, 0 elsewhere */",
        f"for (j = 0; j < {n}; j++) {{",
        *ind(
            [
                "const {T} *restrict y = S[j + 1];",
                "const int last = seg_last[j];",
                f"for (i = j; i <= last; i++) {{",
                "    M[i][j] = M[j][i] = y[0] * F[i][0] + y[1] * F[i][1] + y[2] * F[i][2] + y[3] * F[i][3]"
                " + y[4] * F[i][4] + y[5] * F[i][5];",
                "}",
                f"for (i = last + 1; i < {n}; i++) M[i][j] = M[j][i] = {z};",
            ]
        ),
        "}",
    ]
    return tables, body


def jacobian(e: Emitter, end: tuple[int, list[float]], end_name: str) -> tuple[Lines, Lines]:
    n, z = e.n, e.lit(0.0)
    slot = end[0]
    chain = e.t.ancestors(slot - 1)
    tables = e.segment_tables(False) + _end_table(e, end, end_name)
    tables += e._int_table("chain", chain, "the segments that move the end frame, root first")
    body = [
        "int i, k;",
        *e.trig_lines(),
        f"{{T}} W[{n + 1}][9], Wp[{n + 1}][3]; /* pose of each segment's aligned frame wrt the root */",
        *e.world_root(),
        f"for (k = 0; k < 6; k++) for (i = 0; i < {n}; i++) J[k][i] = {z};",
    ]
    if not chain:  # the end frame is welded to the root
        return [], ["int i, k;", "(void)q;", f"for (k = 0; k < 6; k++) for (i = 0; i < {n}; i++) J[k][i] = {z};"]
    loop = [
        "const int s = chain[k] + 1, ps = seg_parent[chain[k]];",
        "i = chain[k];",
        "{T} r[9], p[3];",
        *e.local_pose("r", "p", False),
        "{",
        *ind(e.world_pose("ps", "s")),
        "}",
    ]
    col_rev = [
        "const {T} d0 = pe0 - Wp[s][0], d1 = pe1 - Wp[s][1], d2 = pe2 - Wp[s][2];",
        "J[0][i] = W[s][2]; J[1][i] = W[s][5]; J[2][i] = W[s][8];",
        "J[3][i] = W[s][5] * d2 - W[s][8] * d1;",
        "J[4][i] = W[s][8] * d0 - W[s][2] * d2;",
        "J[5][i] = W[s][2] * d1 - W[s][5] * d0;",
    ]
    col_pri = [f"J[0][i] = {z}; J[1][i] = {z}; J[2][i] = {z};", "J[3][i] = W[s][2]; J[4][i] = W[s][5]; J[5][i] = W[s][8];"]
    body += [
        "/* world poses along the chain */",
        f"for (k = 0; k < {len(chain)}; k++) {{",
        *ind(loop),
        "}",
        "{",
        *ind(
            [
                "/* the end frame's origin; then one column per joint of the chain */",
                "const {T} *restrict c = end_c[0], *restrict R = W[end_slot], *restrict o = Wp[end_slot];",
                "const {T} pe0 = o[0] + R[0] * c[9] + R[1] * c[10] + R[2] * c[11];",
                "const {T} pe1 = o[1] + R[3] * c[9] + R[4] * c[10] + R[5] * c[11];",
                "const {T} pe2 = o[2] + R[6] * c[9] + R[7] * c[10] + R[8] * c[11];",
                "(void)pe0; (void)pe1; (void)pe2; /* unused when every joint is prismatic */",
                f"for (k = 0; k < {len(chain)}; k++) {{",
                *ind(
                    [
                        "const int s = chain[k] + 1;",
                        "i = chain[k];",
                        *_by_kind(e, col_rev, col_pri),
                    ]
                ),
                "}",
            ]
        ),
        "}",
    ]
    return tables, body


def aba(e: Emitter) -> tuple[Lines, Lines]:
    """Articulated-body algorithm in root coordinates (Pinocchio's world convention)."""
    n, z = e.n, e.lit(0.0)
    g = [e.lit(-v) for v in e.gravity]
    tables = e.segment_tables(True)
    six = [
        "/* IA = the 6x6 spatial inertia [I, [h]x; [h]x^T, m 1] (row-major), pA = v x* I v */",
        "{T} *restrict ia = IA[s];",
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
        "PA[s][0] = v[1] * nv2 - v[2] * nv1 + v[4] * fv2 - v[5] * fv1;",
        "PA[s][1] = v[2] * nv0 - v[0] * nv2 + v[5] * fv0 - v[3] * fv2;",
        "PA[s][2] = v[0] * nv1 - v[1] * nv0 + v[3] * fv1 - v[4] * fv0;",
        "PA[s][3] = v[1] * fv2 - v[2] * fv1;",
        "PA[s][4] = v[2] * fv0 - v[0] * fv2;",
        "PA[s][5] = v[0] * fv1 - v[1] * fv0;",
    ]
    outward1 = [
        *e.motion_subspace(),
        "{",
        *ind(
            [
                "/* twist, and the bias acceleration c = v x S qd */",
                "{T} *restrict v = V[s], *restrict x = S[s];",
                "const {T} a0 = x[0] * qd[i], a1 = x[1] * qd[i], a2 = x[2] * qd[i];",
                "const {T} b0 = x[3] * qd[i], b1 = x[4] * qd[i], b2 = x[5] * qd[i];",
                "v[0] = V[ps][0] + a0; v[1] = V[ps][1] + a1; v[2] = V[ps][2] + a2;",
                "v[3] = V[ps][3] + b0; v[4] = V[ps][4] + b1; v[5] = V[ps][5] + b2;",
                "C[s][0] = v[1] * a2 - v[2] * a1; C[s][1] = v[2] * a0 - v[0] * a2; C[s][2] = v[0] * a1 - v[1] * a0;",
                "C[s][3] = v[1] * b2 - v[2] * b1 + v[4] * a2 - v[5] * a1;",
                "C[s][4] = v[2] * b0 - v[0] * b2 + v[5] * a0 - v[3] * a2;",
                "C[s][5] = v[0] * b1 - v[1] * b0 + v[3] * a1 - v[4] * a0;",
                "{",
                *ind(["{T} I[10];", "{", *ind(e.world_inertia("I")), "}", *six]),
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
        "Uu[s] = tau[i] - ux;",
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
        "qdd[i] = qa;",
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
        _zero("V[0]", 6, z),
        f"for (k = 0; k < 36; k++) IA[0][k] = {z};",
        _zero("PA[0]", 6, z),
        f"A[0][0] = {z}; A[0][1] = {z}; A[0][2] = {z}; A[0][3] = {g[0]}; A[0][4] = {g[1]}; A[0][5] = {g[2]};",
        "/* pass 1 (outward): world poses, S, twists, bias accelerations, rigid-body inertias */",
        *_world_outward(e, outward1),
        "/* pass 2 (inward): project each articulated inertia through its joint into the parent */",
        *_inward(e, inward),
        "/* pass 3 (outward): accelerations */",
        *_outward(e, outward2),
    ]
    return tables, body
