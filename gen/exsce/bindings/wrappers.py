"""The generated C batch wrappers: ``<prefix>_<solver>_batch(n, ...)`` runs a solver on n states.

Every port of a solver becomes one pointer to ``n`` contiguous row-major copies of the
port's array (``n × shape``). A solver of the unrolled shape has a lane function
(:mod:`exsce.codegen.lanes`, ``<solver>_lanes``: the same statements on W states at once, in
structure-of-arrays form, vectorized by the compiler): the wrapper copies each block of W states
into its lanes, calls it and copies the outputs back, and runs the last ``n mod W`` states (and a
block the lane function declines: an angle beyond the range of its sine polynomial) through the
one-state function. Other solvers (the compact shape) are called once per state. Every element of
every output is written (the Jacobian: its full entry point, not the support one), so
:class:`~exsce.bindings.library.SolverLibrary` passes uninitialised output arrays. The file is C99 and
compiles with ``-Wall -Wextra -Werror -pedantic`` like the solvers.
"""

from __future__ import annotations

import math

from exsce.codegen import GeneratedSources
from exsce.codegen.lanes import LANES, has_lanes, lane_function, lane_name, lane_signature
from exsce.ir import Port


def port_shape(port: Port) -> tuple[int, ...]:
    """The C array shape of ``port`` (a zero dimension is declared as 1)."""
    return tuple(max(1, d) for d in port.shape)


def batch_name(function: str) -> str:
    return f"{function}_batch"


def _argument(port: Port, index: str) -> str:
    shape = port_shape(port)
    size = math.prod(shape)
    const = "const " if port.direction == "in" else ""
    if len(shape) == 1:
        return f"{port.name} + {index} * {size}"
    rest = "".join(f"[{d}]" for d in shape[1:])
    return f"({const}double (*){rest})({port.name} + {index} * {size})"


def lane_sources(gen: GeneratedSources) -> dict[str, str]:
    """The lane functions' sources of ``gen`` by file name (``<function>_lanes.c``)."""
    out = {}
    for fn in gen.functions.values():
        text = lane_function(fn)
        if text is not None:
            out[f"{lane_name(fn.name)}.c"] = text
    return out


def _one_state(fn_name: str, ports: list[Port], index: str) -> str:
    """The call of the one-state function ``fn_name`` on state ``index`` of the batch."""
    return f"{fn_name}({', '.join(_argument(p, index) for p in ports)});"


def _copy_out(name: str, size: int) -> list[str]:
    """The copy of output ``name`` (``size`` elements per state) from the block's lanes back to the batch.
    With AVX (a native build on x86-64): element by element, the block's states inner, an order that
    compilers vectorize with shuffles, where state by state (the elements inner: a stride-8 read) stays one
    load and store per element: with -O3 -march=native (AVX-512) the 10 000-state Gen3 CRBA batch (49
    outputs per state) took 0.29 ms instead of 0.42 (best of 150 rounds). Without AVX (SSE2 at -O2, other
    CPUs) state by state, 10 % faster there (the same CRBA: 0.92 against 1.02 ms CPU, best of 3 runs)."""
    w = LANES
    by_element = f"{name}[(i + l) * {size} + e] = {name}_l[e * {w} + l];"
    return [
        "#if defined(__AVX__)",
        f"            for (e = 0; e < {size}; ++e) {{",
        f"                for (l = 0; l < {w}; ++l) {by_element}",
        "            }",
        "#else",
        f"            for (l = 0; l < {w}; ++l) {{",
        f"                for (e = 0; e < {size}; ++e) {by_element}",
        "            }",
        "#endif",
    ]


def _lane_block(fn_name: str, ports: list[Port]) -> list[str]:
    """The wrapper's loop over the blocks of :data:`LANES` states: copy in, lane call, copy out (a block
    the lane function declines: one state at a time)."""
    w = LANES
    ins = [p for p in ports if p.direction == "in"]
    outs = [p for p in ports if p.direction != "in"]
    size = {p.name: math.prod(port_shape(p)) for p in ports}

    def cast(p: Port) -> str:
        rest = "".join(f"[{d}]" for d in (*port_shape(p)[1:], w))
        return f"({'const ' if p.direction == 'in' else ''}double (*){rest}){p.name}_l"

    lines = [
        f"    for (; i + {w} <= n; i += {w}) {{",
        *(f"        double {p.name}_l[{size[p.name]} * {w}];" for p in ports),
        f"        for (l = 0; l < {w}; ++l) {{",
        *(
            f"            for (e = 0; e < {size[p.name]}; ++e) {p.name}_l[e * {w} + l] = "
            f"{p.name}[(i + l) * {size[p.name]} + e];"
            for p in ins
        ),
        "        }",
        f"        if ({lane_name(fn_name)}({', '.join(cast(p) for p in (*ins, *outs))})) {{",
        "            /* the outputs back (with AVX element by element: vectorized with shuffles) */",
        *(line for p in outs for line in _copy_out(p.name, size[p.name])),
        "        } else {",
        f"            for (l = i; l < i + {w}; ++l) {{",
        f"                {_one_state(fn_name, ports, 'l')}",
        "            }",
        "        }",
        "    }",
    ]
    return lines


def batch_source(gen: GeneratedSources) -> str:
    """The C source of the batch wrappers of every function in ``gen`` (with :func:`lane_sources`)."""
    lines = [
        f"/* Batch wrappers of the {gen.prefix} solvers for the exsce Python bindings (exsce.compile).",
        " * <solver>_batch(n, ...) runs <solver> on n states; each pointer holds n contiguous",
        " * row-major copies of the solver's array parameter. A solver with a lane function (<solver>_lanes:",
        f" * {LANES} states at once, structure of arrays) runs blocks of {LANES} states through it and the rest",
        " * one state at a time. Every element of every output is written. */",
        "#include <stddef.h>",
        f'#include "{gen.header_name}"',
        "",
    ]
    for fn in gen.functions.values():
        ports = fn.algorithm.ports
        params = ", ".join(f"{'const ' if p.direction == 'in' else ''}double *restrict {p.name}" for p in ports)
        # (the Jacobian's full entry point: the outputs are not zeroed, SolverLibrary.call)
        lanes = has_lanes(fn)
        if lanes:
            lines.append(f"{lane_signature(fn.name, ports)};")
        lines += [
            f"void {batch_name(fn.name)}(size_t n, {params});",
            f"void {batch_name(fn.name)}(size_t n, {params})",
            "{",
            "    size_t i = 0;",
        ]
        if lanes:
            lines.append("    size_t l, e;")
            lines += _lane_block(fn.name, ports)
        lines += [
            "    for (; i < n; ++i) {",
            f"        {_one_state(fn.name, ports, 'i')}",
            "    }",
            "}",
            "",
        ]
    return "\n".join(lines)
