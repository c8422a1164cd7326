"""Human- and machine-readable descriptions of a :class:`RobotModel` (text, JSON, DOT)."""

from __future__ import annotations

from typing import Any

from exsce.model.index import JointType, RobotModel


def _axis_text(axis: tuple[float, float, float]) -> str:
    names = {(1.0, 0.0, 0.0): "+x", (0.0, 1.0, 0.0): "+y", (0.0, 0.0, 1.0): "+z"}
    names |= {(-1.0, 0.0, 0.0): "-x", (0.0, -1.0, 0.0): "-y", (0.0, 0.0, -1.0): "-z"}
    return names.get(axis, "(" + ", ".join(f"{v:.6g}" for v in axis) + ")")


def model_to_json(model: RobotModel) -> dict[str, Any]:
    """A JSON-ready summary: name, root, dof, total_mass, joints, bodies, frames."""
    index = {j.name: i for i, j in enumerate(model.movable_joints())}
    return {
        "name": model.name,
        "root": model.root,
        "root_frame": model.body(model.root).reference_frame,
        "dof": model.dof,
        "total_mass": model.total_mass,
        "base_mass": model.base_mass,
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
        f"total mass: {model.total_mass:.6g} kg moving, {model.base_mass:.6g} kg fixed to the root",
        "",
        "joints (q index, name, type, parent -> child, axis, limits):",
    ]
    index = {j.name: i for i, j in enumerate(model.movable_joints())}
    for j in model.joints:
        q = f"q[{index[j.name]}]" if j.name in index else "  -  "
        lim = j.limits
        parts = []
        if lim.lower is not None or lim.upper is not None:
            parts.append(f"[{lim.lower:g}, {lim.upper:g}]" if lim.lower is not None and lim.upper is not None else "")
        if lim.velocity is not None:
            parts.append(f"v<={lim.velocity:g}")
        if lim.effort is not None:
            parts.append(f"effort<={lim.effort:g}")
        axis = _axis_text(j.axis) if j.dof else ""
        lines.append(
            f"  {q:6} {j.name:24} {j.type.value:9} {j.parent} -> {j.child}  {axis}  {' '.join(p for p in parts if p)}"
        )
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
