"""A generated C function, and what every code shape (unrolled, compact) needs to make one: the
description of each built-in solver and the scalar precisions."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

from exsce.codegen.emit import PRECISIONS, Precision
from exsce.errors import UsageError
from exsce.ir import Algorithm

if TYPE_CHECKING:
    from exsce.codegen.lower import Program

DESCRIPTIONS = {
    "fpk": "forward position kinematics (pose of every body and of the end frame wrt the root)",
    "fvk": "forward velocity kinematics (twist of every body in its own frame)",
    "fak": "forward acceleration kinematics (spatial acceleration of every body, without gravity)",
    "rne": "inverse dynamics by the recursive Newton-Euler algorithm, with gravity",
    "rne_fext": "inverse dynamics (RNE, with gravity) with an external wrench on every body",
    "gravity": "gravity compensation torques",
    "aba": "forward dynamics by the articulated-body algorithm, with gravity (qdd from q, qd, tau)",
    "crba": "joint-space mass matrix M(q) by the composite-rigid-body algorithm (full symmetric n x n)",
    "controller": "the controller of the control loop: tau from the measured q, qd (see exsce.synth.controllers)",
    "jacobian": "geometric Jacobian of the end frame, LOCAL_WORLD_ALIGNED: J[r][k], rows [wx wy wz vx vy vz] "
    "(angular first, root-frame axes, v = velocity of the end frame's origin), column k = joint k",
}

#: The scalar types of the generated code (``--precision``); the IR does not depend on it.
PRECISION_NAMES = tuple(PRECISIONS)


@dataclass
class CFunction:
    """One generated solver function."""

    algorithm: Algorithm
    signature: str
    source: str
    statements: int
    sincos: int
    port_docs: list[str] = field(default_factory=list)
    structs: list[str] = field(default_factory=list)  # typedefs of its struct parameters (for the header)
    #: further entry points of the file with the same parameters, (description, signature) for the header
    #: (the Jacobian's support entry point, exsce.codegen.jacobian_entry)
    entries: list[tuple[str, str]] = field(default_factory=list)
    #: the unrolled shape's lowered program and the options it was emitted with (None for the compact
    #: shape), from which :mod:`exsce.codegen.lanes` emits the same statements over several states
    program: Program | None = field(default=None, repr=False, compare=False)
    trig: str = "batch"
    precision: str = "double"

    @property
    def name(self) -> str:
        return self.algorithm.name


def precision_of(name: str) -> Precision:
    """The :class:`~exsce.codegen.emit.Precision` named ``name`` (``"double"`` or ``"float"``)."""
    if name not in PRECISIONS:
        raise UsageError(f"unknown precision {name!r} (choose from {', '.join(PRECISION_NAMES)})")
    return PRECISIONS[name]
