# ruff: noqa: E501  (lines of generated C)
"""C99 bodies of the compact solvers: ``static const`` model tables and loops over segments.

Conventions (see :mod:`exsce.codegen.compact.tables`): segment ``i`` (movable joint ``i``, coordinate
``i``) lives in slot ``i + 1`` of the per-call arrays; slot 0 is the root (zero twist, the base
acceleration ``[0; -g]``, and a sink for what bodies welded to the root transmit). Rotations are
row-major 3x3 (``r[3 * row + col]``); spatial vectors ``[angular; linear]``.

* Kinematics and RNE work in the segments' aligned local frames (joint axis ``+z``: ``S = e_z`` or
  ``e_{z+3}``), each joint's transform computed once per call and reused by both sweeps.
* CRBA, ABA and the Jacobian work in root-frame ("world") coordinates at the root origin (as
  Pinocchio's world convention): world poses once, world motion subspaces ``S``, world inertias
  accumulated inward by plain additions; CRBA's ``M[i][j] = S_jᵀ (IC_i S_i)`` for ``j`` an ancestor of
  ``i``, ABA's articulated inertias ``IA_parent += IA - U Uᵀ / D`` with ``U = IA S``.
"""

from __future__ import annotations

from collections.abc import Callable

from exsce.codegen.compact.tables import IDENTITY, PRISMATIC, Tables
from exsce.codegen.emit import Precision


class Emitter:
    """Writes the tables and the loops of one solver function for one model."""

    def __init__(self, tables: Tables, real: Precision, trig: str, gravity: tuple[float, ...]) -> None:
        self.t = tables
        self.real = real
        self.T = real.c_type
        self.trig = trig
        self.gravity = gravity
        self.n = len(tables.segments)
        self.floating = tables.base is not None
        self.mimic = tables.mimic

    @property
    def revolute(self) -> list[int]:
        """The revolute segments."""
        return [k for k, s in enumerate(self.t.segments) if s.kind != PRISMATIC]

    @property
    def trig_index(self) -> str:
        """The entry of segment i's sine and cosine in ``sn``, ``cs``."""
        return "seg_trig[i]" if self.dense_trig else "i"

    @property
    def dense_trig(self) -> bool:
        """Sines and cosines of the revolute coordinates only, gathered (``rev_joint``, ``seg_trig``):
        when at least one joint in five is prismatic (measured: the gather of the revolute coordinates
        costs about an eighth of a sine-cosine pair)."""
        nr = len(self.revolute)
        return not self.mimic and 4 * (self.n - nr) >= nr and nr < self.n

    # -- coordinates of segment i ---------------------------------------------------------------
    def qexpr(self) -> str:
        """The coordinate of segment ``i`` (inside a loop over ``i``)."""
        if self.mimic:
            return "(seg_g[i] * q[seg_q[i]] + seg_o[i])"
        return "q[i + 7]" if self.floating else "q[i]"

    def vexpr(self, name: str) -> str:
        """The velocity (``name`` "qd") or acceleration ("qdd") of segment ``i``'s coordinate."""
        if self.mimic:
            return f"(seg_g[i] * {name}[seg_v[i]])"
        return f"{name}[i + 6]" if self.floating else f"{name}[i]"

    def vindex(self, i: str = "i") -> str:
        """The qd/tau index of segment ``i``'s coordinate (a mimic joint's: its master's)."""
        if self.mimic:
            return f"seg_v[{i}]"
        return f"{i} + 6" if self.floating else i

    def force_out(self, port: str, value: str) -> str:
        """Store the generalized force ``value`` of segment ``i`` (mimic: add g·value to the master's)."""
        if self.mimic:
            return f"{port}[seg_v[i]] += seg_g[i] * ({value});"
        return f"{port}[{self.vindex()}] = {value};"

    @property
    def nv(self) -> int:
        return (
            len({s.v for s in self.t.segments}) + (6 if self.floating else 0)
            if self.mimic
            else self.n + (6 if self.floating else 0)
        )

    def base_pose(self, r: str, p: str) -> list[str]:
        """r[9], p[3] (declared by the caller) = the floating base's pose wrt the root: the constant
        free-flyer placement times (rotation of the normalised quaternion q[3..6], position q[0..2])."""
        assert self.t.base is not None
        x0 = self.t.base.x0
        ident = x0 == IDENTITY
        rq, pq = (r, p) if ident else ("rq", "pq")
        out = [
            "/* the floating base: quaternion (x, y, z, w) = q[3..6], normalised by s = 2 / |q|^2 */",
            "const {T} qx = q[3], qy = q[4], qz = q[5], qw = q[6];",
            "const {T} qs = 2 / (qx * qx + qy * qy + qz * qz + qw * qw);",
        ]
        if not ident:
            out.append("{T} rq[9], pq[3];")
        out += [
            f"{rq}[0] = 1 - qs * (qy * qy + qz * qz); {rq}[1] = qs * (qx * qy - qz * qw); {rq}[2] = qs * (qx * qz + qy * qw);",
            f"{rq}[3] = qs * (qx * qy + qz * qw); {rq}[4] = 1 - qs * (qx * qx + qz * qz); {rq}[5] = qs * (qy * qz - qx * qw);",
            f"{rq}[6] = qs * (qx * qz - qy * qw); {rq}[7] = qs * (qy * qz + qx * qw); {rq}[8] = 1 - qs * (qx * qx + qy * qy);",
            f"{pq}[0] = q[0]; {pq}[1] = q[1]; {pq}[2] = q[2];",
        ]
        if not ident:
            out.append("{")
            out.append("    const {T} *restrict x0 = base_x0[0];")
            for a in range(3):
                for b in range(3):
                    out.append(
                        f"    {r}[{3 * a + b}] = x0[{3 * a}] * rq[{b}] + x0[{3 * a + 1}] * rq[{3 + b}] + x0[{3 * a + 2}] * rq[{6 + b}];"
                    )
            for a in range(3):
                out.append(
                    f"    {p}[{a}] = x0[{9 + a}] + x0[{3 * a}] * pq[0] + x0[{3 * a + 1}] * pq[1] + x0[{3 * a + 2}] * pq[2];"
                )
            out.append("}")
        return out

    def base_tables(self, inertia: bool, placement: bool = True) -> list[str]:
        if self.t.base is None:
            return []
        b = self.t.base
        out: list[str] = []
        if placement and b.x0 != IDENTITY:
            out += self._table(
                "base_x0",
                [[*b.x0[0], *b.x0[1]]],
                [f"joint {b.joint}"],
                "placement of the floating joint wrt the root: rotation rows, position",
            )
        if inertia:
            out += self._table(
                "base_inertia",
                [[b.mass, *b.h, *b.inertia]],
                [f"bodies {', '.join(b.bodies)}"],
                "inertia of the floating base (and the bodies welded to it) in its frame",
            )
        return out

    # -- literals and tables --------------------------------------------------------------------
    def lit(self, v: float) -> str:
        s = self.real.literal(float(v) + 0.0)
        return s

    def _table(self, name: str, rows: list[list[float]], comments: list[str], what: str) -> list[str]:
        width = len(rows[0]) if rows else 1
        out = [f"/* {what} */", f"static const {self.T} {name}[{max(1, len(rows))}][{width}] = {{"]
        for row, c in zip(rows, comments, strict=True):
            out.append(f"    {{{', '.join(self.lit(v) for v in row)}}}, /* {c} */")
        if not rows:
            out.append(f"    {{{', '.join(['0'] * width)}}},")
        out.append("};")
        return out

    def _vector(self, name: str, values: list[float], what: str) -> list[str]:
        vals = values or [0.0]
        return [
            f"/* {what} */",
            f"static const {self.T} {name}[{len(vals)}] = {{{', '.join(self.lit(v) for v in vals)}}};",
        ]

    def _int_table(self, name: str, values: list[int], what: str) -> list[str]:
        vals = values or [0]
        return [f"/* {what} */", f"static const int {name}[{len(vals)}] = {{{', '.join(map(str, vals))}}};"]

    def segment_tables(self, inertia: bool, base: bool = True) -> list[str]:
        """``seg_parent`` (and the mimic and kind tables), ``seg_x0``, (``base``) the floating base's tables
        and (``inertia``) ``seg_inertia``."""
        segs = self.t.segments
        names = [
            f"{i}: joint {s.joint}" + (f" (bodies {', '.join(s.bodies)})" if s.bodies else "")
            for i, s in enumerate(segs)
        ]
        root = "the floating base" if self.floating else "the root"
        out = self._int_table(
            "seg_parent", [s.parent + 1 for s in segs], f"slot of each segment's parent (0: {root}), by joint index"
        )
        if self.mimic:
            out += self._int_table(
                "seg_q", [s.q for s in segs], "q index of each joint's coordinate (mimic: the master's)"
            )
            out += self._int_table("seg_v", [s.v for s in segs], "qd/tau index of each joint's coordinate")
            out += self._vector("seg_g", [s.g for s in segs], "mimic multiplier of each joint (1: an own coordinate)")
            out += self._vector("seg_o", [s.o for s in segs], "mimic offset of each joint")
        if self.t.has_prismatic:
            out += self._int_table("seg_kind", [s.kind for s in segs], "0 revolute, 1 prismatic (about/along +z)")
        if self.dense_trig:
            rev = self.revolute
            out += self._int_table("rev_joint", rev, "the revolute joints, in the order of sn, cs")
            out += self._int_table(
                "seg_trig",
                [rev.index(k) if k in rev else len(rev) for k in range(len(segs))],
                f"entry of each joint's sine and cosine in sn, cs ({len(rev)}: a prismatic joint, sin 0 and cos 1)",
            )
        out += self._table(
            "seg_x0",
            [[*s.x0[0], *s.x0[1]] for s in segs],
            names,
            "pose of each joint's aligned frame (axis +z) wrt its parent's at q = 0: rotation rows, position",
        )
        if base:
            out += self.base_tables(inertia)
        if inertia:
            out += self._table(
                "seg_inertia",
                [[s.mass, *s.h, *s.inertia] for s in segs],
                names,
                "inertia of each segment (its body and those welded to it) in its aligned frame: "
                "m, m c (3), I about the origin (xx xy xz yy yz zz)",
            )
        return out

    def body_tables(self, poses: bool = True) -> list[str]:
        """``body_slot`` and (``poses``) ``body_c``."""
        rows = self.t.bodies
        out = self._int_table("body_slot", [b.segment + 1 for b in rows], "slot of each body's segment (0: the root)")
        if not poses:
            return out
        out += self._table(
            "body_c",
            [[*b.c[0], *b.c[1]] for b in rows],
            [f"{k}: body {b.name}" for k, b in enumerate(rows)],
            "pose of each body's reference frame in its segment's aligned frame: rotation rows, position",
        )
        return out

    # -- code snippets --------------------------------------------------------------------------
    def trig_lines(self) -> list[str]:
        T, n = self.T, self.n
        if n == 0:
            return [f"const {T} sn[1] = {{0}}, cs[1] = {{1}}; /* no joint */", "(void)sn; (void)cs;"]
        out = [f"{T} sn[{n}], cs[{n}]; /* sines and cosines of the joint coordinates, all at once */"]
        angles = "(q + 7)" if self.floating else "q"
        if self.dense_trig:
            nr = len(self.revolute)
            if nr == 0:
                return [f"const {T} sn[1] = {{0}}, cs[1] = {{1}}; /* no revolute joint */", "(void)sn; (void)cs;"]
            out = [
                f"{T} sn[{nr + 1}], cs[{nr + 1}], ang[{nr}]; /* sines and cosines of the revolute joints' coordinates"
                f" (joint i's: entry seg_trig[i]; {nr}: none) */",
                f"for (i = 0; i < {nr}; i++) ang[i] = q[rev_joint[i]{' + 7' if self.floating else ''}];",
                f"sn[{nr}] = {self.lit(0.0)}; cs[{nr}] = {self.lit(1.0)};",
            ]
            angles = "ang"
            n = nr
        if self.mimic:
            out.append(f"{T} ang[{n}];")
            out.append(f"for (i = 0; i < {n}; i++) ang[i] = {self.qexpr()};")
            angles = "ang"
        if self.trig == "batch":
            out.append(f"exsce_sincos_n({n}, {angles}, sn, cs);")
        else:
            sin, cos = self.real.fn("sin"), self.real.fn("cos")
            out.append(f"for (i = 0; i < {n}; i++) {{ sn[i] = {sin}({angles}[i]); cs[i] = {cos}({angles}[i]); }}")
        return out

    def chain_trig_lines(self, length: int) -> list[str]:
        """Like :meth:`trig_lines`, for the segments listed in the table ``chain`` only (``sn[i]``/``cs[i]``
        are set for those ``i``): a Jacobian of a tree needs the end frame's ancestors only."""
        T, n = self.T, self.n
        out = [
            f"{T} sn[{n + 1}], cs[{n + 1}]; /* sines and cosines of the chain's joint coordinates */",
            f"{T} ang[{length}], sk[{length}], ck[{length}];",
            f"for (k = 0; k < {length}; k++) {{ i = chain[k]; ang[k] = {self.qexpr()}; }}",
        ]
        if self.trig == "batch":
            out.append(f"exsce_sincos_n({length}, ang, sk, ck);")
        else:
            sin, cos = self.real.fn("sin"), self.real.fn("cos")
            out.append(f"for (k = 0; k < {length}; k++) {{ sk[k] = {sin}(ang[k]); ck[k] = {cos}(ang[k]); }}")
        at = "seg_trig[chain[k]]" if self.dense_trig else "chain[k]"  # local_pose reads sn[trig_index]
        out.append(f"for (k = 0; k < {length}; k++) {{ sn[{at}] = sk[k]; cs[{at}] = ck[k]; }}")
        return out

    def local_pose(self, r: str, p: str, decl: bool) -> list[str]:
        """Lines (inside the loop over ``i``) computing segment i's pose in its parent frame into r, p."""
        T = self.T
        out = [f"const {T} *restrict x0 = seg_x0[i];"]
        if decl:
            out.append(f"{T} {r}[9], {p}[3];")
        rev = [
            f"const {T} sq = sn[{self.trig_index}], cq = cs[{self.trig_index}];",
            *(
                f"{r}[{3 * a}] = cq * x0[{3 * a}] + sq * x0[{3 * a + 1}]; "
                f"{r}[{3 * a + 1}] = cq * x0[{3 * a + 1}] - sq * x0[{3 * a}]; {r}[{3 * a + 2}] = x0[{3 * a + 2}];"
                for a in range(3)
            ),
            f"{p}[0] = x0[9]; {p}[1] = x0[10]; {p}[2] = x0[11];",
        ]
        if not self.t.has_prismatic:
            return out + rev
        pri = [
            " ".join(f"{r}[{k}] = x0[{k}];" for k in range(9)),
            f"const {T} qi = {self.qexpr()};",
            *(f"{p}[{a}] = x0[{9 + a}] + x0[{3 * a + 2}] * qi;" for a in range(3)),
        ]
        return [*out, "if (seg_kind[i] == 0) {", *ind(rev), "} else {", *ind(pri), "}"]

    @staticmethod
    def to_distal(r: str, p: str, src: str, dst: str) -> list[str]:
        """dst = X⁻¹ src: a motion vector of the parent frame in the child frame."""
        return [
            f"const {{T}} t0 = {src}[3] + {src}[1] * {p}[2] - {src}[2] * {p}[1];",
            f"const {{T}} t1 = {src}[4] + {src}[2] * {p}[0] - {src}[0] * {p}[2];",
            f"const {{T}} t2 = {src}[5] + {src}[0] * {p}[1] - {src}[1] * {p}[0];",
            *(
                f"{dst}[{k}] = {r}[{k}] * {src}[0] + {r}[{3 + k}] * {src}[1] + {r}[{6 + k}] * {src}[2];"
                for k in range(3)
            ),
            *(f"{dst}[{3 + k}] = {r}[{k}] * t0 + {r}[{3 + k}] * t1 + {r}[{6 + k}] * t2;" for k in range(3)),
        ]

    @staticmethod
    def add_to_proximal(r: str, p: str, src: str, dst: str) -> list[str]:
        """dst += X src: a wrench of the child frame in the parent frame."""
        out = [
            *(
                f"const {{T}} f{k} = {r}[{3 * k}] * {src}[3] + {r}[{3 * k + 1}] * {src}[4] + {r}[{3 * k + 2}] * {src}[5];"
                for k in range(3)
            ),
            *(
                f"const {{T}} n{k} = {r}[{3 * k}] * {src}[0] + {r}[{3 * k + 1}] * {src}[1] + {r}[{3 * k + 2}] * {src}[2];"
                for k in range(3)
            ),
            f"{dst}[0] += n0 + {p}[1] * f2 - {p}[2] * f1;",
            f"{dst}[1] += n1 + {p}[2] * f0 - {p}[0] * f2;",
            f"{dst}[2] += n2 + {p}[0] * f1 - {p}[1] * f0;",
            f"{dst}[3] += f0; {dst}[4] += f1; {dst}[5] += f2;",
        ]
        return out

    @staticmethod
    def inertia_apply(inertia: str, src: str, n: str, f: str) -> list[str]:
        """n, f (declared) = I · src for a 10-number inertia (m, h, I about the origin)."""
        I, s = inertia, src  # noqa: E741
        return [
            f"const {{T}} {n}0 = {I}[4] * {s}[0] + {I}[5] * {s}[1] + {I}[6] * {s}[2] + {I}[2] * {s}[5] - {I}[3] * {s}[4];",
            f"const {{T}} {n}1 = {I}[5] * {s}[0] + {I}[7] * {s}[1] + {I}[8] * {s}[2] + {I}[3] * {s}[3] - {I}[1] * {s}[5];",
            f"const {{T}} {n}2 = {I}[6] * {s}[0] + {I}[8] * {s}[1] + {I}[9] * {s}[2] + {I}[1] * {s}[4] - {I}[2] * {s}[3];",
            f"const {{T}} {f}0 = {I}[0] * {s}[3] - {I}[2] * {s}[2] + {I}[3] * {s}[1];",
            f"const {{T}} {f}1 = {I}[0] * {s}[4] - {I}[3] * {s}[0] + {I}[1] * {s}[2];",
            f"const {{T}} {f}2 = {I}[0] * {s}[5] - {I}[1] * {s}[1] + {I}[2] * {s}[0];",
        ]

    def world_pose(self, ps: str, s: str) -> list[str]:
        """W[s], Wp[s] = world pose of slot ``ps`` · (r, p)."""
        out = [f"const {{T}} *restrict Rp = W[{ps}], *restrict pp = Wp[{ps}];"]
        for a in range(3):
            for b in range(3):
                out.append(
                    f"W[{s}][{3 * a + b}] = Rp[{3 * a}] * r[{b}] + Rp[{3 * a + 1}] * r[{3 + b}] + Rp[{3 * a + 2}] * r[{6 + b}];"
                )
        for a in range(3):
            out.append(
                f"Wp[{s}][{a}] = pp[{a}] + Rp[{3 * a}] * p[0] + Rp[{3 * a + 1}] * p[1] + Rp[{3 * a + 2}] * p[2];"
            )
        return out

    def world_root(self) -> list[str]:
        """Slot 0's world pose: the identity (the fixed root), or the floating base's pose."""
        if self.floating:
            return ["{", *ind(self.base_pose("W[0]", "Wp[0]")), "}"]
        one, zero = self.lit(1.0), self.lit(0.0)
        return [f"W[0][{k}] = {one if k in (0, 4, 8) else zero};" for k in range(9)] + [
            f"Wp[0][0] = {zero}; Wp[0][1] = {zero}; Wp[0][2] = {zero};"
        ]

    def motion_subspace(self) -> list[str]:
        """S[s] (world, at the root origin) of slot s from W[s], Wp[s] (inside the loop over i)."""
        z = self.lit(0.0)
        rev = [
            "S[s][0] = W[s][2]; S[s][1] = W[s][5]; S[s][2] = W[s][8];",
            "S[s][3] = Wp[s][1] * W[s][8] - Wp[s][2] * W[s][5];",
            "S[s][4] = Wp[s][2] * W[s][2] - Wp[s][0] * W[s][8];",
            "S[s][5] = Wp[s][0] * W[s][5] - Wp[s][1] * W[s][2];",
        ]
        if not self.t.has_prismatic:
            return rev
        pri = [
            f"S[s][0] = {z}; S[s][1] = {z}; S[s][2] = {z};",
            "S[s][3] = W[s][2]; S[s][4] = W[s][5]; S[s][5] = W[s][8];",
        ]
        return ["if (seg_kind[i] == 0) {", *ind(rev), "} else {", *ind(pri), "}"]

    @staticmethod
    def world_inertia(dst: str, src: str = "seg_inertia[i]", slot: str = "s") -> list[str]:
        """dst[10] = the inertia ``src`` of slot ``slot`` in world coordinates about the root origin."""
        out = [
            f"const {{T}} *restrict li = {src}, *restrict R = W[{slot}], *restrict o = Wp[{slot}];",
            "const {T} m = li[0];",
            "const {T} hr0 = R[0] * li[1] + R[1] * li[2] + R[2] * li[3];",
            "const {T} hr1 = R[3] * li[1] + R[4] * li[2] + R[5] * li[3];",
            "const {T} hr2 = R[6] * li[1] + R[7] * li[2] + R[8] * li[3];",
            "const {T} h0 = hr0 + m * o[0], h1 = hr1 + m * o[1], h2 = hr2 + m * o[2];",
            "/* A = R I (I symmetric: xx xy xz yy yz zz = li[4..9]) */",
        ]
        sym = [[4, 5, 6], [5, 7, 8], [6, 8, 9]]
        for a in range(3):
            for b in range(3):
                out.append(
                    f"const {{T}} A{a}{b} = R[{3 * a}] * li[{sym[0][b]}] + R[{3 * a + 1}] * li[{sym[1][b]}] "
                    f"+ R[{3 * a + 2}] * li[{sym[2][b]}];"
                )
        out.append(
            "const {T} d = 2 * (o[0] * hr0 + o[1] * hr1 + o[2] * hr2) + m * (o[0] * o[0] + o[1] * o[1] + o[2] * o[2]);"
        )
        hr = ["hr0", "hr1", "hr2"]
        h = ["h0", "h1", "h2"]
        idx = {(0, 0): 4, (0, 1): 5, (0, 2): 6, (1, 1): 7, (1, 2): 8, (2, 2): 9}
        out.append(f"{dst}[0] = m; {dst}[1] = h0; {dst}[2] = h1; {dst}[3] = h2;")
        for (a, b), k in idx.items():
            rot = f"A{a}0 * R[{3 * b}] + A{a}1 * R[{3 * b + 1}] + A{a}2 * R[{3 * b + 2}]"
            shift = f" - {hr[a]} * o[{b}] - o[{a}] * {h[b]}" + (" + d" if a == b else "")
            out.append(f"{dst}[{k}] = {rot}{shift};")
        return out

    def fmt(self, lines: list[str]) -> list[str]:
        return [line.replace("{T}", self.T) for line in lines]


def ind(lines: list[str], k: int = 1) -> list[str]:
    return [("    " * k + line) if line else "" for line in lines]


Builder = Callable[[Emitter], tuple[list[str], list[str]]]  # -> (tables, body lines)
