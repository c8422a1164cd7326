"""exsce: an Executable Scenario workbench for robot software.

The generator side (exsce-gen) turns composable JSON-LD robot models (comp-rob2b
vocabulary) or URDF into validated kinematic trees, synthesized solvers and C99 code.
"""

__version__ = "0.1.0"
