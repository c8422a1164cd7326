"""Human- and machine-readable descriptions of a :class:`RobotModel` (text, JSON, DOT)."""

from __future__ import annotations

from typing import Any

from exsce.model.index import Joint, JointType, RobotModel


def _axis_text(axis: tuple[float, float, float]) -> str:
    names = {(1.0, 0.0, 0.0): "+x", (0.0, 1.0, 0.0): "+y", (0.0, 0.0, 1.0): "+z"}
    names |= {(-1.0, 0.0, 0.0): "-x", (0.0, -1.0, 0.0): "-y", (0.0, 0.0, -1.0): "-z"}
    return names.get(axis, "(" + ", ".join(f"{v:.6g}" for v in axis) + ")")


#: Units of the numbers in :func:`model_to_json` (SI; limits depend on the joint type).
UNITS = {
    "mass": "kg",
    "com": "m",
    "revolute limits": {"lower": "rad", "upper": "rad", "velocity": "rad/s", "effort": "N·m"},
    "prismatic limits": {"lower": "m", "upper": "m", "velocity": "m/s", "effort": "N"},
}


def limits_text(joint: Joint) -> str:
    """A joint's limits with units: ``[-2, 2] rad  v <= 1.5 rad/s  effort <= 30 N·m``."""
    lim = joint.limits
    if not joint.dof:
        return ""
    units = UNITS[f"{joint.type.value} limits"]
    assert isinstance(units, dict)
    parts = []
    if lim.lower is not None and lim.upper is not None:
        parts.append(f"[{lim.lower:g}, {lim.upper:g}] {units['lower']}")
    elif lim.lower is not None:
        parts.append(f"q >= {lim.lower:g} {units['lower']}")
    elif lim.upper is not None:
        parts.append(f"q <= {lim.upper:g} {units['upper']}")
    else:
        parts.append("q unlimited")
    if lim.velocity is not None:
        parts.append(f"v <= {lim.velocity:g} {units['velocity']}")
    if lim.effort is not None:
        parts.append(f"effort <= {lim.effort:g} {units['effort']}")
    return "  ".join(parts)


def model_to_json(model: RobotModel) -> dict[str, Any]:
    """A JSON-ready summary: name, root, dof, masses, joints, bodies, frames (SI units, see ``units``).

    ``total_mass`` is the mass of the bodies the joints move (as Pinocchio's
    ``computeTotalMass``), also given as ``moving_mass``; ``base_mass`` is that of the
    root and the bodies fixed to it, which no solver output depends on.
    """
    index = {j.name: i for i, j in enumerate(model.movable_joints())}
    return {
        "name": model.name,
        "root": model.root,
        "root_frame": model.body(model.root).reference_frame,
        "dof": model.dof,
        "total_mass": model.total_mass,
        "moving_mass": model.total_mass,
        "base_mass": model.base_mass,
        "units": UNITS,
        "joints": [
            {
                "name": j.name,
                "iri": j.iri,
                "type": j.type.value,
                "parent": j.parent,
                "child": j.child,
                "coordinate": index.get(j.name),
                "axis": list(j.axis) if j.dof else None,
                "limits": {
                    "lower": j.limits.lower,
                    "upper": j.limits.upper,
                    "velocity": j.limits.velocity,
                    "effort": j.limits.effort,
                },
            }
            for j in model.joints
        ],
        "bodies": [
            {
                "name": b.name,
                "iri": b.iri,
                "reference_frame": b.reference_frame,
                "parent_joint": b.parent_joint,
                "mass": b.inertia.mass if b.inertia else 0.0,
                "com": list(b.inertia.com) if b.inertia else None,
            }
            for b in model.bodies
        ],
        "frames": [{"name": f.name, "body": f.body} for f in model.frames],
        "sources": list(model.sources),
    }


def model_summary(model: RobotModel) -> str:
    """A readable multi-line summary for ``exsce-gen inspect``."""
    kinds = {t: sum(1 for j in model.joints if j.type is t) for t in JointType}
    kind_text = ", ".join(f"{n} {t.value}" for t, n in kinds.items() if n)
    lines = [
        f"model:      {model.name}",
        f"root:       {model.root} (frame {model.body(model.root).reference_frame})",
        f"DoF:        {model.dof}",
        f"bodies:     {len(model.bodies)}",
        f"joints:     {len(model.joints)} ({kind_text or 'none'})",
        f"mass:       {model.total_mass:.6g} kg moved by the joints (JSON total_mass and moving_mass)",
        f"            {model.base_mass:.6g} kg in the root and the bodies fixed to it (JSON base_mass; "
        "no solver output depends on it)",
        "",
        "joints (q index, name, type, parent -> child, axis, limits: position, velocity, effort):",
    ]
    index = {j.name: i for i, j in enumerate(model.movable_joints())}
    for j in model.joints:
        q = f"q[{index[j.name]}]" if j.name in index else "  -  "
        axis = _axis_text(j.axis) if j.dof else ""
        lines.append(f"  {q:6} {j.name:24} {j.type.value:9} {j.parent} -> {j.child}  {axis}  {limits_text(j)}".rstrip())
    lines += ["", "bodies (name, mass, centre of mass in the body frame):"]
    for b in model.bodies:
        if b.inertia:
            com = ", ".join(f"{c:.6g}" for c in b.inertia.com)
            lines.append(f"  {b.name:28} {b.inertia.mass:10.6g} kg  ({com})")
        else:
            lines.append(f"  {b.name:28} {'massless':>13}")
    return "\n".join(lines)


def model_to_dot(model: RobotModel) -> str:
    """Graphviz DOT of the kinematic tree: bodies as boxes, joints as labelled edges."""
    out = ["digraph kinematic_tree {", "  rankdir=TB;", '  node [shape=box, fontname="Helvetica"];']
    for b in model.bodies:
        mass = f"\\n{b.inertia.mass:.4g} kg" if b.inertia else "\\nmassless"
        out.append(f'  "{b.name}" [label="{b.name}{mass}"];')
    for j in model.joints:
        style = ", style=dashed" if j.type is JointType.FIXED else ""
        axis = f"\\n{_axis_text(j.axis)}" if j.dof else ""
        out.append(f'  "{j.parent}" -> "{j.child}" [label="{j.name}\\n{j.type.value}{axis}"{style}];')
    out.append("}")
    return "\n".join(out) + "\n"
