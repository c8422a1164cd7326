"""The generated joint-limit stage ``<prefix>_joint_limits.[ch]`` (templates ``joint_limits.h.j2``,
``joint_limits.c.j2``): part of the solvers library of every project whose controller declares it
(pd, cartesian-damping, cartesian-impedance; see :mod:`exsce.synth.joint_limits`), run by the sim,
mujoco and kinova_gen3 loops on the controller's command each cycle. It calls the library's
``<prefix>_aba`` and ``<prefix>_rne``; its guarantee and assumptions are in the header's comment.
"""

from __future__ import annotations

from exsce.codegen.jinja_env import env
from exsce.codegen.trajectory import module_context
from exsce.ir import Algorithm
from exsce.model.index import RobotModel


def has_joint_limits(controller: Algorithm) -> bool:
    """Whether ``controller`` declares the stage (its params struct holds the stage's members)."""
    return "joint-limits" in controller.parameters


def joint_limit_files(model: RobotModel, controller: Algorithm, prefix: str, header: str) -> dict[str, str]:
    """``include/<prefix>_joint_limits.h`` and ``src/<prefix>_joint_limits.c``; none when the controller
    does not declare the stage."""
    if not has_joint_limits(controller):
        return {}
    defaults = {p.member: p.default or () for p in controller.ports if p.group == "params"}
    doc = [
        f"{j.name}: qd_max {defaults['qd_max'][i]:g}, q in [{defaults['q_min'][i]:g}, {defaults['q_max'][i]:g}], "
        f"qdd_brake {defaults['qdd_brake'][i]:g}, tau_max {defaults['tau_max'][i]:g}"
        for i, j in enumerate(model.movable_joints())
    ]
    common = {
        **module_context(model, prefix, header),
        "aba": f"{prefix}_aba",
        "rne": f"{prefix}_rne",
        "crba": f"{prefix}_crba",
        "limit_doc": doc,
    }
    return {
        f"include/{prefix}_joint_limits.h": env.get_template("joint_limits.h.j2").render(**common),
        f"src/{prefix}_joint_limits.c": env.get_template("joint_limits.c.j2").render(**common),
    }
