"""Write a :class:`~exsce.env.plan.Plan` back in its own syntax (v1 or v2), keeping flags, indices, variables."""

from __future__ import annotations

import math

from exsce.env import plan as P


def _n(v: P.Num, kind: P.Kind = "length") -> str:
    if isinstance(v, P.VarRef):
        return ("-" if v.negate else "") + v.name
    if kind == "angle":
        d = round(math.degrees(v), 9)
        return f"{d!r} deg" if math.radians(d) == v else f"{v!r} rad"
    return f"{float(v)!r} m"


def _shape(s: P.Shape, second: str = "length") -> str:
    if isinstance(s, P.Rectangle):
        return f"Rectangle width={_n(s.width)}, {second}={_n(s.length)}"
    if isinstance(s, P.Circle):
        return f"Circle radius={_n(s.radius)}"
    pts = ",\n".join(f"            ({_n(x)}, {_n(y)})" for x, y in s.points)
    return f"Polygon points:[\n{pts}\n        ]"


def _wall(ref: P.FrameRef | P.WallRef, this: str | None = None) -> str:
    if isinstance(ref, P.WallRef):
        return ref.label()
    if ref.space is None:
        return "world"
    base = "this" if ref.space == this else ref.space
    return base if ref.wall is None else f"{base}.walls[{ref.wall}]"


def _this(wall: int | None) -> str:
    return "this" if wall is None else f"this.walls[{wall}]"


def _v1_pose(p: P.Pose, ind: str) -> list[str]:
    z = f", z: {_n(p.z)}" if p.has_z else ""
    return [
        f"{ind}pose:",
        f"{ind}    translation: x: {_n(p.x)}, y: {_n(p.y)}{z}",
        f"{ind}    rotation: {_n(p.angle, 'angle')}",
    ]


def write_v1(plan: P.Plan, header: str = "") -> str:
    """The plan in v1 (``.floorplan``) syntax."""
    out = [header] if header else []
    out.append(f"Floor plan: {plan.name}")
    for v in plan.variables.values():
        out.append(f"    {'metres' if v.kind == 'length' else 'degrees'} {v.name} = {_n(v.value, v.kind)}")
    for s in plan.spaces:
        pl = s.placement
        out += [f"    Space {s.name}:", f"        shape: {_shape(s.shape)}", "        location:"]
        out += [f"            from: {_wall(pl.wrt)}", f"            to: {_this(pl.of_wall)}"]
        out += _v1_pose(pl.pose, "            ")
        out += ["            not aligned"] if pl.not_aligned else []
        out += ["            spaced"] if pl.spaced else []
        if s.thickness is not None:
            out.append(f"        wall thickness: {_n(s.thickness)}")
        if s.height is not None:
            out.append(f"        wall height: {_n(s.height)}")
        if s.features:
            out.append("        features:")
        for f in s.features:
            out += [f"            {f.kind.capitalize()} {f.name}:", f"                shape: {_shape(f.shape)}"]
            out += [f"                height: {_n(f.height)}", f"                from: {_this(f.wrt_wall)}"]
            out += _v1_pose(f.pose, "                ")
    for o in plan.openings:
        out += [f"    {o.kind.capitalize()} {o.name}:", f"        in: {' and '.join(w.label() for w in o.walls)}"]
        out.append(f"        shape: Rectangle width={_n(o.width)}, height={_n(o.height)}")
        pose = P.Pose(o.pose.x, o.pose.y, o.pose.z, o.pose.angle, True)
        out += _v1_pose(pose, "        ")
    out += ["    Default values:", f"        Wall thickness: {_n(plan.default_thickness or 0.0)}"]
    out.append(f"        Wall height: {_n(plan.default_height or 0.0)}")
    return "\n".join(out) + "\n"


def _vec(items: list[tuple[str, P.Num]], kind: P.Kind = "length") -> str:
    return ", ".join(f"{a}: {_n(v, kind)}" for a, v in items)


def write_v2(plan: P.Plan, header: str = "") -> str:
    """The plan in v2 (``.fpm``) syntax."""
    out = [header] if header else []
    out.append(f"Floor plan: {plan.name}")
    if plan.default_thickness is not None or plan.default_height is not None:
        out += ["    Defaults:", "        walls:"]
        if plan.default_thickness is not None:
            out.append(f"            thickness: {_n(plan.default_thickness)}")
        if plan.default_height is not None:
            out.append(f"            height: {_n(plan.default_height)}")
    for v in plan.variables.values():
        out.append(f"    var {v.name} = {_n(v.value, v.kind)}")
    for s in plan.spaces:
        pl, p = s.placement, s.placement.pose
        out += [f"    Space {s.name}:", f"        shape: {_shape(s.shape)}", "        location:"]
        out += [f"            wrt: {_wall(pl.wrt, s.name)}", f"            of: {_this(pl.of_wall)}"]
        out += [
            f"            translation: {_vec([('x', p.x), ('y', p.y)])}",
            f"            rotation: z: {_n(p.angle, 'angle')}",
        ]
        out += ["            not aligned"] if pl.not_aligned else []
        out += ["            spaced"] if pl.spaced else []
        if s.thickness is not None or s.height is not None:
            out.append("        walls:")
            if s.thickness is not None:
                out.append(f"            thickness: {_n(s.thickness)}")
            if s.height is not None:
                out.append(f"            height: {_n(s.height)}")
        if s.features:
            out.append("        features:")
        for f in s.features:
            fp = f.pose
            out += [f"            {f.kind.capitalize()} {f.name}:", f"                shape: {_shape(f.shape)}"]
            out += [
                f"                height: {_n(f.height)}",
                "                location:",
                f"                    wrt: {_this(f.wrt_wall)}",
            ]
            out += [f"                    translation: {_vec([('x', fp.x), ('y', fp.y), ('z', fp.z)])}"]
            out += [f"                    rotation: z: {_n(fp.angle, 'angle')}"]
    for o in plan.openings:
        op = o.pose
        out += [
            f"    {o.kind.capitalize()} {o.name}:",
            f"        shape: Rectangle width={_n(o.width)}, height={_n(o.height)}",
        ]
        out += ["        location:", f"            in: {' and '.join(w.label() for w in o.walls)}"]
        out += [
            f"            translation: {_vec([('x', op.x), ('y', op.y), ('z', op.z)])}",
            f"            rotation: y: {_n(op.angle, 'angle')}",
        ]
    return "\n".join(out) + "\n"


def write(plan: P.Plan, header: str = "") -> str:
    """The plan in the syntax it was read from."""
    return write_v1(plan, header) if plan.syntax == "v1" else write_v2(plan, header)
