"""The synthesis stage: solvers as sweeps of composable steps over the kinematic tree.

Public API: :func:`synthesize_solver` (built-in solvers), :func:`synthesize` with a
user-made :class:`SolverSpec`, the :class:`Step` protocol and the built-in steps in
:mod:`exsce.synth.steps`, and :func:`algorithm_to_jsonld`.
"""

from exsce.synth.framework import (
    Blackboard,
    Direction,
    SolverSpec,
    Step,
    Sweep,
    SynthContext,
    SynthesisError,
    c_identifier,
    prune,
    synthesize,
)
from exsce.synth.operators import OPERATORS, register_operator
from exsce.synth.solvers import DEFAULT_GRAVITY, SOLVERS, default_end_frame, solver_spec, synthesize_solver

__all__ = [
    "DEFAULT_GRAVITY",
    "OPERATORS",
    "SOLVERS",
    "Blackboard",
    "Direction",
    "SolverSpec",
    "Step",
    "Sweep",
    "SynthContext",
    "SynthesisError",
    "c_identifier",
    "default_end_frame",
    "prune",
    "register_operator",
    "solver_spec",
    "synthesize",
    "synthesize_solver",
]
