"""A tiny symbolic scalar expression builder with constant folding and hash-consing.

Lowering an algorithm (see :mod:`exsce.codegen.lower`) evaluates every operator on
symbolic scalars. Each scalar is an ``int`` handle into one :class:`ExprGraph`:

* structurally equal expressions get the same handle (hash-consing), so common
  subexpressions are shared for free;
* operations on constants are folded, and the neutral and absorbing elements
  (``0``, ``1``, ``-1``) are exploited, so structural zeros of the model vanish;
* signs are normalised (constants in products are positive, negation is pulled out)
  so that ``0.5*x`` and ``-0.5*x`` share the product.

Nodes are created in dependency order, so the creation order is a valid schedule.
All work is O(1) per created node: lowering is linear in the size of the algorithm.
"""

from __future__ import annotations

import math

# Node kinds
CONST = "const"
INPUT = "input"
ADD = "+"
SUB = "-"
MUL = "*"
DIV = "/"
NEG = "neg"
SIN = "sin"
COS = "cos"
SQRT = "sqrt"
FMAX = "fmax"
FMIN = "fmin"

Node = tuple  # (kind, *operands)


class ExprGraph:
    """A DAG of scalar expressions; handles are ``int`` indices into :attr:`nodes`."""

    def __init__(self) -> None:
        self.nodes: list[Node] = []
        self._index: dict[Node, int] = {}
        #: optional per-node tag (the operator that first created it), for comments
        self.tags: list[str] = []
        self.tag = ""
        self.zero = self.const(0.0)
        self.one = self.const(1.0)

    # -- construction -----------------------------------------------------------------
    def _make(self, node: Node) -> int:
        h = self._index.get(node)
        if h is None:
            h = len(self.nodes)
            self.nodes.append(node)
            self.tags.append(self.tag)
            self._index[node] = h
        return h

    def const(self, value: float) -> int:
        """A numeric constant (finite)."""
        v = float(value) + 0.0  # normalise -0.0
        if not math.isfinite(v):
            raise ValueError(f"non-finite constant {value!r}")
        return self._make((CONST, v))

    def input(self, array: str, index: tuple[int, ...]) -> int:
        """Element ``index`` of the input array ``array``."""
        return self._make((INPUT, array, index))

    def is_const(self, h: int) -> bool:
        return self.nodes[h][0] == CONST

    def value(self, h: int) -> float | None:
        """The constant value of ``h``, or ``None`` when it is not constant."""
        n = self.nodes[h]
        return n[1] if n[0] == CONST else None

    def neg(self, a: int) -> int:
        n = self.nodes[a]
        if n[0] == CONST:
            return self.const(-n[1])
        if n[0] == NEG:
            return n[1]
        if n[0] == SUB:
            return self._make((SUB, n[2], n[1]))
        return self._make((NEG, a))

    def add(self, a: int, b: int) -> int:
        na, nb = self.nodes[a], self.nodes[b]
        if na[0] == CONST and nb[0] == CONST:
            return self.const(na[1] + nb[1])
        if na[0] == CONST and na[1] == 0.0:
            return b
        if nb[0] == CONST and nb[1] == 0.0:
            return a
        if nb[0] == NEG:
            return self.sub(a, nb[1])
        if na[0] == NEG:
            return self.sub(b, na[1])
        if nb[0] == CONST:
            a, b, na, nb = b, a, nb, na
        if na[0] == CONST:
            # fold constants through one level: c1 + (c2 ± x), c1 + (x ± c2)
            if nb[0] in (ADD, SUB) and self.nodes[nb[1]][0] == CONST:
                c = self.const(na[1] + self.nodes[nb[1]][1])
                return self.add(c, nb[2]) if nb[0] == ADD else self.sub(c, nb[2])
            if nb[0] in (ADD, SUB) and self.nodes[nb[2]][0] == CONST:
                c2 = self.nodes[nb[2]][1]
                return self.add(nb[1], self.const(na[1] + (c2 if nb[0] == ADD else -c2)))
            if na[1] < 0.0:
                return self.sub(b, self.const(-na[1]))
        if a > b:
            a, b = b, a
        return self._make((ADD, a, b))

    def sub(self, a: int, b: int) -> int:
        na, nb = self.nodes[a], self.nodes[b]
        if na[0] == CONST and nb[0] == CONST:
            return self.const(na[1] - nb[1])
        if nb[0] == CONST and nb[1] == 0.0:
            return a
        if na[0] == CONST and na[1] == 0.0:
            return self.neg(b)
        if a == b:
            return self.zero
        if nb[0] == NEG:
            return self.add(a, nb[1])
        if na[0] == NEG:
            return self.neg(self.add(na[1], b))
        if nb[0] == CONST and nb[1] < 0.0:
            return self.add(a, self.const(-nb[1]))
        return self._make((SUB, a, b))

    def mul(self, a: int, b: int) -> int:
        na, nb = self.nodes[a], self.nodes[b]
        if na[0] == CONST and nb[0] == CONST:
            return self.const(na[1] * nb[1])
        if nb[0] == CONST:
            a, b, na, nb = b, a, nb, na
        if na[0] == CONST:
            c = na[1]
            if c == 0.0:
                return self.zero
            if c == 1.0:
                return b
            if c == -1.0:
                return self.neg(b)
            if c < 0.0:
                return self.neg(self.mul(self.const(-c), b))
            if nb[0] == NEG:
                return self.neg(self.mul(a, nb[1]))
            if nb[0] == MUL and self.nodes[nb[1]][0] == CONST:
                return self.mul(self.const(c * self.nodes[nb[1]][1]), nb[2])
            return self._make((MUL, a, b))
        if na[0] == NEG and nb[0] == NEG:
            return self.mul(na[1], nb[1])
        if na[0] == NEG:
            return self.neg(self.mul(na[1], b))
        if nb[0] == NEG:
            return self.neg(self.mul(a, nb[1]))
        if a > b:
            a, b = b, a
        return self._make((MUL, a, b))

    def div(self, a: int, b: int) -> int:
        """``a / b`` (``b`` must not be a constant zero)."""
        na, nb = self.nodes[a], self.nodes[b]
        if nb[0] == CONST:
            if nb[1] == 0.0:
                raise ZeroDivisionError("division by a constant zero")
            if na[0] == CONST:
                return self.const(na[1] / nb[1])
            if nb[1] == 1.0:
                return a
            if nb[1] == -1.0:
                return self.neg(a)
        if na[0] == CONST and na[1] == 0.0:
            return self.zero
        if na[0] == NEG:
            return self.neg(self.div(na[1], b))
        if nb[0] == NEG:
            return self.neg(self.div(a, nb[1]))
        return self._make((DIV, a, b))

    def sin(self, a: int) -> int:
        v = self.value(a)
        if v is not None:
            return self.const(math.sin(v))
        return self._make((SIN, a))

    def cos(self, a: int) -> int:
        v = self.value(a)
        if v is not None:
            return self.const(math.cos(v))
        return self._make((COS, a))

    def sqrt(self, a: int) -> int:
        """``sqrt(a)`` (C99 ``sqrt``); a constant operand must be >= 0."""
        v = self.value(a)
        if v is not None:
            if v < 0.0:
                raise ValueError(f"sqrt of the negative constant {v!r}")
            return self.const(math.sqrt(v))
        return self._make((SQRT, a))

    def fmax(self, a: int, b: int) -> int:
        """``fmax(a, b)`` (C99: the larger; the other operand when one is a NaN)."""
        return self._minmax(FMAX, a, b)

    def fmin(self, a: int, b: int) -> int:
        """``fmin(a, b)`` (C99: the smaller; the other operand when one is a NaN)."""
        return self._minmax(FMIN, a, b)

    def _minmax(self, kind: str, a: int, b: int) -> int:
        va, vb = self.value(a), self.value(b)
        if va is not None and vb is not None:
            return self.const(max(va, vb) if kind == FMAX else min(va, vb))
        if a == b:
            return a
        if a > b:  # commutative: one node for fmax(a, b) and fmax(b, a)
            a, b = b, a
        return self._make((kind, a, b))

    # -- small vector helpers (lists of handles) -----------------------------------------
    def dot(self, u: list[int], v: list[int]) -> int:
        acc = self.zero
        for a, b in zip(u, v, strict=True):
            acc = self.add(acc, self.mul(a, b))
        return acc

    def vadd(self, u: list[int], v: list[int]) -> list[int]:
        return [self.add(a, b) for a, b in zip(u, v, strict=True)]

    def vsub(self, u: list[int], v: list[int]) -> list[int]:
        return [self.sub(a, b) for a, b in zip(u, v, strict=True)]

    def vneg(self, u: list[int]) -> list[int]:
        return [self.neg(a) for a in u]

    def scale(self, s: int, u: list[int]) -> list[int]:
        return [self.mul(s, a) for a in u]

    def cross(self, u: list[int], v: list[int]) -> list[int]:
        return [
            self.sub(self.mul(u[1], v[2]), self.mul(u[2], v[1])),
            self.sub(self.mul(u[2], v[0]), self.mul(u[0], v[2])),
            self.sub(self.mul(u[0], v[1]), self.mul(u[1], v[0])),
        ]

    def matvec(self, m: list[list[int]], v: list[int]) -> list[int]:
        """``m @ v`` with ``m`` given row by row."""
        return [self.dot(row, v) for row in m]

    def matTvec(self, m: list[list[int]], v: list[int]) -> list[int]:
        """``m.T @ v`` with ``m`` given row by row."""
        return [self.dot([m[0][j], m[1][j], m[2][j]], v) for j in range(3)]

    def matmul(self, a: list[list[int]], b: list[list[int]]) -> list[list[int]]:
        return [[self.dot(a[i], [b[0][j], b[1][j], b[2][j]]) for j in range(3)] for i in range(3)]

    def norm(self, u: list[int]) -> int:
        """The Euclidean norm ``sqrt(u · u)``."""
        return self.sqrt(self.dot(u, u))

    def consts(self, values) -> list[int]:
        return [self.const(v) for v in values]

    # -- analysis --------------------------------------------------------------------------
    def operands(self, h: int) -> tuple[int, ...]:
        n = self.nodes[h]
        if n[0] in (CONST, INPUT):
            return ()
        return tuple(n[1:])

    def live(self, roots: list[int]) -> list[bool]:
        """Which nodes the ``roots`` depend on (one reverse pass, linear time)."""
        mark = [False] * len(self.nodes)
        for r in roots:
            mark[r] = True
        for h in range(len(self.nodes) - 1, -1, -1):
            if mark[h]:
                for o in self.operands(h):
                    mark[o] = True
        return mark
