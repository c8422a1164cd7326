"""The Jacobian's two entry points, the same in both code shapes (issue 24).

* ``<prefix>_jacobian_support(q, J)`` writes only the columns of the joints that move the end frame (its
  *support*, fixed at generation time) and leaves every other element of ``J`` untouched: fill ``J``
  with zeros once, the other columns are never written (Pinocchio's ``computeFrameJacobian`` contract).
* ``<prefix>_jacobian(q, J)`` writes every element of ``J``: it clears ``J`` (one loop over its
  contiguous 6 x nv elements, left out when every column is a support column) and calls the support
  function. One clear of the whole array, not one per run of non-support columns: compilers turn each
  such loop into one ``memset``/``rep stos`` whose start-up dominates (measured on a 100-joint tree, 7
  runs: 2-3x slower than the one clear).
"""

from __future__ import annotations

from collections.abc import Sequence

from exsce.ir import Algorithm, Port

SUFFIX = "_support"


def support_name(function: str) -> str:
    """The C name of the support entry point of the Jacobian ``function``."""
    return f"{function}{SUFFIX}"


def support_signature(signature: str, function: str) -> str:
    """``signature`` (of ``function``) renamed to the support entry point."""
    head = f"void {function}("
    if not signature.startswith(head):
        raise ValueError(f"{signature!r} is not the signature of {function}")
    return f"void {support_name(function)}(" + signature[len(head) :]


def support_description(function: str, columns: Sequence[int], names: Sequence[str]) -> str:
    """The header's comment of the support entry point (``names``: every column's coordinate)."""
    shown = [f"{k} {names[k]}" for k in columns[:12]]
    more = f", ... ({len(columns)} columns)" if len(columns) > 12 else ""
    which = ", ".join(shown) + more if columns else "none: the end frame does not move"
    return (
        f"{function} without clearing: writes only the columns of the joints that move the end frame "
        f"(columns {which}) and leaves every other element of J untouched. Fill J with zeros once; the other "
        "columns are never written (as Pinocchio's computeFrameJacobian). Same parameters as "
        f"{function}, which writes every element"
    )


def jacobian_notes(function: str) -> list[str]:
    """The lines of the Jacobian file's head comment about its reference frame and entry points."""
    return [
        "reference frame: LOCAL_WORLD_ALIGNED (as Pinocchio's); J[r][k], rows [wx wy wz vx vy vz] "
        "(angular first; Pinocchio puts linear first)",
        f"entry points: {support_name(function)} writes the end frame's support columns only (fill J with "
        f"zeros once), {function} every element of J (it clears J and calls the former)",
    ]


def full_function(function: str, signature: str, ports: Sequence[Port], columns: Sequence[int], zero: str) -> list[str]:
    """The C lines of ``function`` (every element of ``J`` written): clear ``J`` unless every column
    is a support column, then call the support entry point. ``zero``: the C literal 0 of the scalar type."""
    j = next(p for p in ports if p.name == "J")
    nv = max(1, j.shape[1])
    args = [p.name for p in ports if p.direction == "in"] + [p.name for p in ports if p.direction != "in"]
    lines = [signature, "{"]
    if len(set(columns)) < j.shape[1] or not columns:
        lines += [
            "    int r, k;",
            f"    /* J's 6 x {nv} elements, contiguous (one memset); then the support's columns */",
            f"    for (r = 0; r < 6; r++) for (k = 0; k < {nv}; k++) J[r][k] = {zero};",
        ]
    lines += [f"    {support_name(function)}({', '.join(args)});", "}"]
    return lines


def entry_points(
    function: str, signature: str, ports: Sequence[Port], columns: Sequence[int], zero: str, names: Sequence[str]
) -> tuple[str, list[str], list[tuple[str, str]]]:
    """What a code shape needs to emit both entry points, given the support ``columns`` (``names``: every
    column's coordinate): the support function's signature (its body is the shape's), the C lines of the full
    ``function`` and the header's entry of the support function (description, signature)."""
    entry = support_signature(signature, function)
    full = full_function(function, signature, ports, columns, zero)
    return entry, full, [(support_description(function, columns, names), entry)]


def ir_support_columns(algorithm: Algorithm) -> list[int]:
    """The support of a synthesized (unrolled) Jacobian: the columns of ``J`` its ``output-column``
    operators fill from a computed column (the others copy the constant zero column)."""
    out = set()
    for op in algorithm.operators.values():
        computed = op.operator == "output-column" and algorithm.data[op.args["from"]].role != "constant"
        if computed and op.params.get("port") == "J":
            out.add(int(op.params["column"]))
    return sorted(out)
