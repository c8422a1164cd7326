"""The synthesis stage: solvers as sweeps of composable steps over the kinematic tree.

Public API: :func:`synthesize_solver` (built-in solvers, incl. ``aba``, ``crba``,
``jacobian``), :func:`synthesize_controller` / :func:`register_controller` (the sim
target's controllers, :mod:`exsce.synth.controllers`), :func:`synthesize` with a
user-made :class:`SolverSpec`, the :class:`Step` protocol and the built-in steps in
:mod:`exsce.synth.steps`, and :func:`algorithm_to_jsonld`.
"""

from exsce.synth.controllers import CONTROLLERS, controller_spec, register_controller, synthesize_controller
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
    "CONTROLLERS",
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
    "controller_spec",
    "default_end_frame",
    "prune",
    "register_controller",
    "register_operator",
    "solver_spec",
    "synthesize",
    "synthesize_controller",
    "synthesize_solver",
]
