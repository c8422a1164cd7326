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
    if not joint.dof or joint.type is JointType.FLOATING:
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


def coordinate_indices(model: RobotModel) -> dict[str, tuple[int, int]]:
    """Joint name -> (index of its first position coordinate in ``q``, of its first velocity
    coordinate in ``qd``/``tau``), for the joints that own coordinates."""
    out: dict[str, tuple[int, int]] = {}
    iq = iv = 0
    for j in model.movable_joints():
        out[j.name] = (iq, iv)
        iq += j.nq
        iv += j.dof
    return out


def mimic_text(joint: Joint) -> str:
    """``= -2·j1 + 0.1`` for a mimic joint, else ``""``."""
    m = joint.mimic
    if m is None:
        return ""
    offset = f" {'-' if m.offset < 0 else '+'} {abs(m.offset):g}" if m.offset else ""
    return f"= {m.multiplier:g}·{m.joint}{offset}"


def floating_text(model: RobotModel) -> str:
    """The DoF line's note on the floating base and mimic joints (``""`` for a plain fixed-base tree)."""
    parts = []
    floating = next((j for j in model.joints if j.type is JointType.FLOATING), None)
    if floating is not None:
        parts.append(
            f"floating base: joint {floating.name} ({model.root} -> {floating.child}), q[0:3] position, "
            "q[3:7] quaternion x y z w; qd[0:6] linear, angular in the base frame"
        )
    mimics = model.mimic_joints()
    if mimics:
        parts.append(f"{len(mimics)} mimic joint{'s' if len(mimics) > 1 else ''} without coordinates")
    return "; ".join(parts)


def model_to_json(model: RobotModel) -> dict[str, Any]:
    """A JSON-ready summary: name, root, dof, masses, joints, bodies, frames (SI units, see ``units``).

    ``total_mass`` is the mass of the bodies the joints move (as Pinocchio's
    ``computeTotalMass``), also given as ``moving_mass``; ``base_mass`` is that of the
    root and the bodies fixed to it, which no solver output depends on.
    """
    index = coordinate_indices(model)
    floating = next((j.name for j in model.joints if j.type is JointType.FLOATING), None)
    return {
        "name": model.name,
        "root": model.root,
        "root_frame": model.body(model.root).reference_frame,
        "dof": model.dof,
        "nq": model.nq,
        "nv": model.nv,
        "floating_base": floating,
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
                "coordinate": index[j.name][1] if j.name in index else None,
                "q_index": index[j.name][0] if j.name in index else None,
                "axis": list(j.axis) if j.dof and j.type is not JointType.FLOATING else None,
                "mimic": (
                    {"joint": j.mimic.joint, "multiplier": j.mimic.multiplier, "offset": j.mimic.offset}
                    if j.mimic
                    else None
                ),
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
    note = floating_text(model)
    lines = [
        f"model:      {model.name}",
        f"root:       {model.root} (frame {model.body(model.root).reference_frame})",
        f"DoF:        {model.dof}" + (f" (nq {model.nq}, nv {model.nv}; {note})" if note else ""),
        f"bodies:     {len(model.bodies)}",
        f"joints:     {len(model.joints)} ({kind_text or 'none'})",
        f"mass:       {model.total_mass:.6g} kg moved by the joints (JSON total_mass and moving_mass)",
        f"            {model.base_mass:.6g} kg in the root and the bodies fixed to it (JSON base_mass; "
        "no solver output depends on it)",
        "",
        "joints (q index, name, type, parent -> child, axis, limits: position, velocity, effort):",
    ]
    index = coordinate_indices(model)
    for j in model.joints:
        q = "  -  "
        if j.name in index:
            q = f"q[{index[j.name][0]}:{index[j.name][0] + j.nq}]" if j.nq > 1 else f"q[{index[j.name][0]}]"
        axis = _axis_text(j.axis) if j.dof and j.type is not JointType.FLOATING else ""
        extra = mimic_text(j) or limits_text(j)
        lines.append(f"  {q:6} {j.name:24} {j.type.value:9} {j.parent} -> {j.child}  {axis}  {extra}".rstrip())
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
        axis = f"\\n{_axis_text(j.axis)}" if j.dof and j.type is not JointType.FLOATING else ""
        axis += f"\\n{mimic_text(j)}" if j.mimic else ""
        out.append(f'  "{j.parent}" -> "{j.child}" [label="{j.name}\\n{j.type.value}{axis}"{style}];')
    out.append("}")
    return "\n".join(out) + "\n"
