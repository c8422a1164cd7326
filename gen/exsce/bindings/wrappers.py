"""The generated C batch wrappers: ``<prefix>_<solver>_batch(n, ...)`` loops over n states.

Every port of a solver becomes one pointer to ``n`` contiguous row-major copies of the
port's array (``n × shape``); the wrapper calls the solver once per state (the Jacobian: its support
entry point ``<prefix>_jacobian_support``, as :class:`~exsce.bindings.library.SolverLibrary` passes zeroed
outputs). The file is
C99 and compiles with ``-Wall -Wextra -Werror -pedantic`` like the solvers.
"""

from __future__ import annotations

import math

from exsce.codegen import GeneratedSources
from exsce.codegen.jacobian_entry import support_name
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


def batch_source(gen: GeneratedSources) -> str:
    """The C source of the batch wrappers of every function in ``gen``."""
    lines = [
        f"/* Batch wrappers of the {gen.prefix} solvers for the exsce Python bindings (exsce.compile).",
        " * <solver>_batch(n, ...) calls <solver> on n states; each pointer holds n contiguous",
        " * row-major copies of the solver's array parameter. The outputs are zeroed by the caller, so the",
        " * Jacobian's wrapper calls its support entry point (which writes the end frame's support columns only). */",
        "#include <stddef.h>",
        f'#include "{gen.header_name}"',
        "",
    ]
    for fn in gen.functions.values():
        ports = fn.algorithm.ports
        params = ", ".join(f"{'const ' if p.direction == 'in' else ''}double *restrict {p.name}" for p in ports)
        args = ", ".join(_argument(p, "i") for p in ports)
        # the Jacobian's support entry point: the bindings pass zeroed outputs (SolverLibrary.call), so
        # writing the support's columns only gives the same J without clearing it a second time
        callee = support_name(fn.name) if fn.algorithm.solver == "jacobian" and fn.entries else fn.name
        lines += [
            f"void {batch_name(fn.name)}(size_t n, {params});",
            f"void {batch_name(fn.name)}(size_t n, {params})",
            "{",
            "    size_t i;",
            "    for (i = 0; i < n; ++i) {",
            f"        {callee}({args});",
            "    }",
            "}",
            "",
        ]
    return "\n".join(lines)
