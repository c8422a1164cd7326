"""exsce: an Executable Scenario workbench for robot software.

The generator side (exsce-gen) turns composable JSON-LD robot models (comp-rob2b
vocabulary) or URDF into validated kinematic trees, synthesized solvers and C99 code.
"""

__version__ = "0.1.0"

__all__ = ["__version__", "compile"]


def __getattr__(name: str):
    """``exsce.compile`` (:func:`exsce.bindings.compile`), imported on first use so that
    ``import exsce`` stays cheap."""
    if name == "compile":
        from exsce.bindings import compile

        return compile
    raise AttributeError(f"module 'exsce' has no attribute {name!r}")
