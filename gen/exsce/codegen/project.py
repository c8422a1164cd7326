"""From a model to C sources and to a complete CMake project for a target."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from exsce import __version__
from exsce.codegen.c_text import verbatim
from exsce.codegen.cfunction import DESCRIPTIONS, CFunction, precision_of
from exsce.codegen.emit import (
    Precision,
    emit_body,
    group_type,
    groups,
    port_declaration,
    signature,
    struct_defaults,
    struct_definitions,
)
from exsce.codegen.gripper import GRIPPER_COLUMNS, GRIPPER_COLUMNS_DOC, gripper_context, gripper_files
from exsce.codegen.jacobian_entry import entry_points, ir_support_columns, jacobian_notes
from exsce.codegen.jinja_env import env as _env
from exsce.codegen.joint_limits import has_joint_limits, joint_limit_files
from exsce.codegen.lower import lower
from exsce.codegen.plugins import PluginSet
from exsce.codegen.trajectory import trajectory_files
from exsce.errors import UsageError
from exsce.ir import Algorithm, Port
from exsce.model.gripper import GripperSpec
from exsce.model.index import JointType, RobotModel
from exsce.output import write_tree
from exsce.synth.framework import c_identifier
from exsce.synth.jsonld import algorithm_jsonld_text
from exsce.synth.solvers import DEFAULT_GRAVITY, SOLVERS, default_end_frame, synthesize_solver

TARGETS = ("print", "sim")


def model_prefix(model: RobotModel) -> str:
    """The C prefix of a model's solvers (its name as a lower-case C identifier)."""
    return c_identifier(model.name).lower()


def header_name(prefix: str) -> str:
    return f"{prefix}_solvers.h"


TRIG = ("batch", "libm")

#: Measured by tests/test_precision.py (which recomputes it and fails when it no longer holds):
#: the float solvers against the double ones on the embedded Gen3, 10 000 random states.
FLOAT_ERROR_NOTE = (
    "Measured error of float vs double (embedded Gen3, 10 000 random states, tests/test_precision.py):\n"
    " * RNE <= {rne} of max|tau| ({rne_abs} N.m), ABA <= {aba} of max|qdd|"
)
FLOAT_ERROR = {"rne": "4e-7", "rne_abs": "2e-5", "aba": "5e-5"}


def _port_doc(port: Port, real: Precision) -> str:
    """``const double q[restrict static 7]``, or ``setpoint->q[7]`` for a struct member."""
    if port.group:
        return f"{port.group}->{port_declaration(port, real).split(' ', 1)[1]}"
    return port_declaration(port, real)


def port_docs(algorithm: Algorithm, real: Precision) -> list[str]:
    """The header's lines documenting each port of ``algorithm``."""
    docs = []
    for p in algorithm.ports:
        what = ", ".join(p.elements) if len(p.elements) <= 12 else f"{', '.join(p.elements[:12])}, ..."
        docs.append(
            f"{'in ' if p.direction == 'in' else 'out'} {_port_doc(p, real)}: {p.quantity}"
            f"{' (' + p.comment + ')' if p.comment else ''}; [{what}]"
        )
    return docs


def generate_function(
    algorithm: Algorithm, *, header: str, trig: str = "batch", precision: str = "double", fold_params: bool = False
) -> CFunction:
    """Lower and emit one algorithm as a C source file text (``trig``, ``precision``: see :func:`emit_body`;
    ``fold_params``: see :func:`exsce.codegen.lower.lower`)."""
    if trig not in TRIG:
        raise UsageError(f"unknown trig implementation {trig!r} (choose from {', '.join(TRIG)})")
    real = precision_of(precision)
    program = lower(algorithm, fold_params)
    sig = signature(algorithm, real)
    entry, full, entries = sig, list[str](), list[tuple[str, str]]()
    if algorithm.solver == "jacobian":  # the support entry point, and the full one calling it
        columns = ir_support_columns(algorithm)
        body = emit_body(program, algorithm.ports, trig, real, lambda port, index: port != "J" or index[1] in columns)
        if not columns:
            body.lines.insert(0, "(void)J; /* the end frame does not move: no column to write */")
        names = algorithm.port("q").elements
        entry, full, entries = entry_points(algorithm.name, sig, algorithm.ports, columns, real.literal(0.0), names)
    else:
        body = emit_body(program, algorithm.ports, trig, real)
    docs = port_docs(algorithm, real)
    notes = [f"gravity (root frame): {algorithm.parameters['gravity']}"] if "gravity" in algorithm.parameters else []
    if "end-frame" in algorithm.parameters:
        notes.append(f"end frame: {algorithm.parameters['end-frame']}")
    if algorithm.solver == "jacobian":
        notes += jacobian_notes(algorithm.name)
    if algorithm.solver == "controller":
        shown = {k: v for k, v in algorithm.parameters.items() if k != "gravity"}
        notes.append(f"controller: {json.dumps(shown, sort_keys=True)}")
    if fold_params and any(p.group == "params" for p in algorithm.ports):
        notes.append("params: folded at generation time (the params argument is not read)")
    if real.name != "double":
        notes.append(f"precision: {real.name} (exsce-gen --precision {real.name})")
    notes.append(f"{body.statements} statements, {body.sincos} sin/cos calls")
    source = _env.get_template("solver.c.j2").render(
        function=algorithm.name,
        description=DESCRIPTIONS.get(algorithm.solver, algorithm.parameters.get("description", algorithm.solver)),
        version=__version__,
        model=algorithm.model,
        solver=algorithm.solver,
        notes=notes,
        header=header,
        signature=entry,
        after=full,
        inputs=[p.name for p in algorithm.ports if p.direction == "in" and not p.group] + groups(algorithm),
        sincos=body.batched_trig,
        memset=body.memset,
        definitions=struct_defaults(algorithm, real),
        precision=real.name,
        body=body.lines,
    )
    return CFunction(
        algorithm,
        sig,
        source,
        body.statements,
        body.sincos,
        docs,
        struct_definitions(algorithm, real),
        entries,
        program,
        trig,
        real.name,
    )


@dataclass
class GeneratedSources:
    """The header and sources of a model's solvers (text, not yet written)."""

    prefix: str
    header_name: str
    header: str
    functions: dict[str, CFunction]  # by solver kind

    def files(self) -> dict[str, str]:
        out = {f"include/{self.header_name}": self.header}
        for fn in self.functions.values():
            out[f"src/{fn.name}.c"] = fn.source
            if fn.algorithm.parameters.get("code-shape") == "compact":
                continue  # no schedule: the tables and loops are the C file itself
            out[f"ir/{fn.name}.ir.json"] = fn.algorithm.dumps()
            out[f"ir/{fn.name}.algorithm.jsonld"] = algorithm_jsonld_text(fn.algorithm)
        return out


def generate_sources(
    model: RobotModel,
    solvers: Sequence[str] = SOLVERS,
    *,
    prefix: str | None = None,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    end_frame: str | None = None,
    trig: str = "batch",
    algorithms: Sequence[Algorithm] = (),
    fold_params: bool = False,
    precision: str = "double",
    shape: str | Mapping[str, str] = "auto",
) -> GeneratedSources:
    """Synthesize, lower and emit the given solvers of ``model`` plus their common header.

    ``algorithms``: further synthesized algorithms (e.g. a controller, a user's solver) to
    emit into the same library, keyed by their ``solver`` kind. ``precision``: the scalar
    type of the code, ``"double"`` or ``"float"`` (the header's ``<prefix>_real``).
    ``shape``: the code shape of the built-in solvers, ``"auto"``, ``"unrolled"``, ``"compact"``
    or a mapping solver -> shape (:func:`exsce.codegen.shapes.choose_shape`); ``algorithms``
    are always unrolled.
    """
    from exsce.codegen.shapes import choose_shape

    real = precision_of(precision)
    prefix = prefix or model_prefix(model)
    hname = header_name(prefix)
    if trig not in TRIG:
        raise UsageError(f"unknown trig implementation {trig!r} (choose from {', '.join(TRIG)})")
    functions = {}
    for s in solvers:
        if choose_shape(model, s, shape, end_frame) == "compact":
            # imported here, not above, to keep the start-up of the unrolled path light (not for a cycle:
            # exsce.codegen.compact imports nothing of this module; tests/test_import_cycles.py)
            from exsce.codegen.compact import compact_function
            from exsce.codegen.compact.ports import compact_signature_algorithm

            algorithm = compact_signature_algorithm(model, s, prefix=prefix, gravity=gravity, end_frame=end_frame)
            functions[s] = compact_function(
                model, algorithm, header=hname, trig=trig, precision=precision, port_docs=port_docs(algorithm, real)
            )
            continue
        algorithm = synthesize_solver(model, s, prefix=prefix, gravity=gravity, end_frame=end_frame)
        functions[s] = generate_function(algorithm, header=hname, trig=trig, precision=precision)
    for algorithm in algorithms:
        if algorithm.solver in functions:
            raise UsageError(f"two algorithms of kind {algorithm.solver!r}")
        functions[algorithm.solver] = generate_function(
            algorithm, header=hname, trig=trig, precision=precision, fold_params=fold_params
        )
    header = _env.get_template("solvers.h.j2").render(
        guard=f"{prefix.upper()}_SOLVERS_H",
        macro=prefix.upper(),
        version=__version__,
        model=model.name,
        root=model.root,
        gravity=list(float(v) + 0.0 for v in gravity),
        joints=[j.name for j in model.movable_joints()],
        bodies=[b.name for b in model.bodies[1:]],
        dof=model.dof,
        nbodies=len(model.bodies) - 1,
        real=real.c_type,
        precision_note=FLOAT_ERROR_NOTE.format(**FLOAT_ERROR) if real.name == "float" else "",
        functions=[
            entry
            for s, f in functions.items()
            for entry in [
                {
                    "description": DESCRIPTIONS.get(s, s) + ("; writes every element of J" if f.entries else ""),
                    "ports": f.port_docs,
                    "signature": f.signature,
                    "structs": f.structs,
                    "defaults": [group_type(f.algorithm, g) for g in groups(f.algorithm)],
                },
                *(
                    {"description": d, "ports": [], "signature": sig, "structs": [], "defaults": []}
                    for d, sig in f.entries
                ),
            ]
        ],
    )
    return GeneratedSources(prefix, hname, header, functions)


def _real_call(call: str, real: str, n_in: int, n_out: int) -> str:
    """The print main's solver ``call`` on ``double in[]``/``out[]`` for a library of scalar type ``real``:
    the state is rounded to ``real`` before the call and the result widened after it."""
    call = call.replace("&in[", "&in_r[").replace(", out)", ", out_r)").replace("double body_pose", f"{real} body_pose")
    return (
        f"    {real} in_r[{n_in}], out_r[{n_out}];\n"
        f"    for (i = 0; i < {n_in}; i++) in_r[i] = ({real})in[i];\n"
        f"{call}\n"
        f"    for (i = 0; i < {n_out}; i++) out[i] = (double)out_r[i];"
    )


def _print_main(model: RobotModel, gen: GeneratedSources, solver: str, precision: str = "double") -> str:
    fn = gen.functions[solver]
    n = model.dof
    nq = model.nq  # q has nq = n + 1 entries with a floating base (its quaternion)
    dims = max(1, n)
    q_default: list[float] = []
    for j in model.movable_joints():  # a floating base at the origin, unrotated (quaternion x y z w)
        q_default += [0.0] * 6 + [1.0] if j.nq == 7 else [float(j.default_position or 0.0)]
    if solver == "fpk":
        n_in, n_out = nq, 12
        call = f"    {fn.name}(&in[0], body_pose, out);"
        call = f"    double body_pose[{max(1, len(model.bodies) - 1)}][12];\n{call}"
        input_doc, output_doc = "q1..qn", "the end-frame pose as 12 numbers (rotation column-major, then position)"
        accept, expected_doc = f"n != {nq}", f"{nq} numbers (q)"
        state = q_default
    elif solver == "gravity":
        n_in, n_out = nq, n
        call = f"    {fn.name}(&in[0], out);"
        input_doc, output_doc = "q1..qn (or q, qd, qdd: only q is used)", "the n joint torques"
        accept, expected_doc = f"n != {nq} && n != {nq + 2 * n}", f"{nq} numbers (q) or {nq + 2 * n} (q qd qdd)"
        state = q_default
    elif solver == "rne":
        n_in, n_out = nq + 2 * n, n
        call = f"    {fn.name}(&in[0], &in[{nq}], &in[{nq + n}], out);"
        input_doc, output_doc = "q1..qn qd1..qdn qdd1..qddn", "the n joint torques"
        accept, expected_doc = f"n != {nq + 2 * n}", f"{nq + 2 * n} numbers (q qd qdd)"
        state = q_default + [0.0] * (2 * n)
    else:
        raise UsageError(f"the print target supports the solvers fpk, rne and gravity, not {solver!r}")
    if n == 0:
        raise UsageError("the model has no movable joint: nothing to solve")
    n_parse = max(n_in, nq + 2 * n)
    if precision != "double":
        call = _real_call(call, f"{gen.prefix}_real", n_in, n_out)
    return _env.get_template("print/main.c.j2").render(
        function=fn.name,
        version=__version__,
        model=model.name,
        header=gen.header_name,
        dof=dims,
        n_in=n_in,
        n_out=n_out,
        n_parse=n_parse,
        default_state=", ".join(repr(v) for v in state),
        default_doc="model default positions" + (", zero velocities and accelerations" if solver == "rne" else "")
        if any(q_default)
        else ("all zeros"),
        call=call,
        input_doc=input_doc,
        output_doc=output_doc,
        accept=accept,
        expected_doc=expected_doc,
    )


@dataclass
class SimOptions:
    """Defaults baked into the sim target's main (all can be overridden on its command line)."""

    duration: float = 5.0
    step: float = 0.001
    q0: Sequence[float] | None = None  # default: the model's default positions (else 0)
    qd0: Sequence[float] | None = None  # default: 0
    log: str = "sim_log.csv"


def _c_list(values: Sequence[float]) -> str:
    return ", ".join(repr(float(v) + 0.0) for v in values)


def _struct_members(algorithm: Algorithm, group: str, variable: str) -> list[dict[str, Any]]:
    """The members of ``algorithm``'s struct parameter ``group`` as the loop's name tables see them:
    name, C pointer to the first element of ``variable``'s member, element count."""
    out = []
    for p in algorithm.ports:
        if p.group != group:
            continue
        size = 1
        for d in p.shape:
            size *= max(1, d)
        first = "".join("[0]" for _ in p.shape)
        out.append({"name": p.member, "ref": f"&{variable}.{p.member}{first}", "size": size})
    return out


def loop_context(
    controller: Algorithm, prefix: str, fold_params: bool = False, model: RobotModel | None = None
) -> dict[str, Any]:
    """Template variables of the sim (and mujoco) loop's run-time inputs: the set-point and
    parameter member tables (``--setpoint``, ``--param``), the trajectory module's prefix, whether
    the controller reads the set-point ``pose`` and (with ``model``) the joints' velocity limits for
    the pose ramp's guard (-1: none given), and whether it has the joint-limit stage."""
    setpoint = _struct_members(controller, "setpoint", "setpoint")
    params = _struct_members(controller, "params", "params")
    velocity = [] if model is None else [j.limits.velocity for j in model.movable_joints()]
    read = {b.port.get("name") for b in controller.data.values() if b.port}
    return {
        "joint_limits": has_joint_limits(controller),
        "reads_pose": "setpoint.pose" in read,
        "velocity_limits": _c_list([v if v is not None and v > 0 else -1.0 for v in velocity]),
        "traj": prefix,
        "setpoint_members": setpoint,
        "param_members": params,
        "params_folded": bool(fold_params and params),
        "max_member_size": max([1, *(m["size"] for m in setpoint + params)]),
    }


def mimic_context(model: RobotModel) -> dict[str, str]:
    """Template variables naming a model's mimic joints in the sim main (empty without): ``mimic_doc``
    (``b = -1·a + 0.1, ...``), and C string literals of the summary's ``coordinates`` and ``mimic`` JSON."""
    mimic = [j for j in model.mimic_joints() if j.mimic is not None]
    if not mimic:
        return {}
    doc = ", ".join(f"{j.name} = {j.mimic.multiplier:g}*{j.mimic.joint} + {j.mimic.offset:g}" for j in mimic if j.mimic)
    coordinates = json.dumps([j.name for j in model.movable_joints()])[1:-1]
    relations = {
        j.name: {"joint": j.mimic.joint, "multiplier": j.mimic.multiplier, "offset": j.mimic.offset}
        for j in mimic
        if j.mimic
    }
    return {
        "mimic_doc": verbatim(doc, "sim: bad joint name"),
        "c_coordinates": _c_string(coordinates),
        "mimic_json": _c_string(json.dumps(relations, sort_keys=True)),
    }


def _c_string(text: str) -> str:
    """A C string literal of ``text`` (JSON of C identifiers and numbers: quotes are all it escapes)."""
    return '"' + text.replace("\\", "\\\\").replace('"', '\\"') + '"'


def _sim_files(
    model: RobotModel,
    gen: GeneratedSources,
    controller: str,
    sim: SimOptions,
    hooks: Sequence[str] = (),
    fold_params: bool = False,
    free: GeneratedSources | None = None,
    gripper: GripperSpec | None = None,
) -> dict[str, str]:
    n = model.dof
    joints = model.movable_joints()
    q0 = [float(j.default_position or 0.0) for j in joints] if sim.q0 is None else [float(v) for v in sim.q0]
    qd0 = [0.0] * n if sim.qd0 is None else [float(v) for v in sim.qd0]
    for name, v in (("q0", q0), ("qd0", qd0)):
        if len(v) != n:
            raise UsageError(f"sim: {name} has {len(v)} values for {n} joints")
    if not sim.step > 0.0 or not sim.duration >= 0.0 or not math.isfinite(sim.step + sim.duration):
        raise UsageError("sim: the step must be > 0 and the duration >= 0")
    if not all(math.isfinite(v) for v in q0 + qd0):
        raise UsageError("sim: q0 and qd0 must be finite")
    verbatim(sim.log, "sim: bad log path")
    limits = [j.limits.effort if j.limits.effort is not None else -1.0 for j in joints]
    dynamics = free or gen  # the simulated robot: the floating model's ABA when it has a free base
    common = {
        "version": __version__,
        "model": model.name,
        "header": dynamics.header_name,
        "dof": n,
        "aba": dynamics.functions["aba"].name,
        "gravity": dynamics.functions["aba"].algorithm.parameters.get("gravity"),
        "floating": free is not None,
    }
    fn = gen.functions["controller"]
    files = {
        "robif_sim.h": _env.get_template("sim/robif_sim.h.j2").render(**common),
        "robif_sim.c": _env.get_template("sim/robif_sim.c.j2").render(**common, effort_limits=_c_list(limits)),
        "main.c": _env.get_template("sim/main.c.j2").render(
            **common,
            controller=controller,
            controller_fn=fn.name,
            joint_names=", ".join(f'"{j.name}"' for j in joints),
            duration=repr(float(sim.duration)),
            step=repr(float(sim.step)),
            q0=_c_list(q0),
            qd0=_c_list(qd0),
            q0_doc=(_c_list(q0) if sim.q0 is not None else "the model's default positions, else 0"),
            qd0_doc=(_c_list(qd0) if sim.qd0 is not None else "0"),
            log=sim.log,
            includes=[],
            cycle_hooks=list(hooks),
            fpk_fn=gen.functions["fpk"].name if "fpk" in gen.functions and free is None else "",
            controller_header=gen.header_name,
            nbodies=max(1, len(model.bodies) - 1),
            **mimic_context(model),
            **loop_context(fn.algorithm, gen.prefix, fold_params, model),
            gripper=gripper_context(model, gripper, gen.prefix) if gripper is not None else None,
        ),
    }
    return files


#: The controllers of a floating-base model on the sim target (they act on the joints; the base is unactuated).
FLOATING_CONTROLLERS = ("gravity", "pd", "zero")


def floating_controller_options(model: RobotModel, controller: str, options: dict | None) -> dict:
    """The controller options of a floating-base model on the sim target (the joint-limit stage off),
    or a :class:`UsageError` for a controller that cannot drive it.

    The controllers see the joints only (:func:`exsce.model.floating.joints_view`) and are synthesized
    with zero gravity: the sim models no contacts, so the robot is in free fall, where uniform gravity
    accelerates every body alike and does not move the joints (the joint torque that compensates it,
    ``g_j - M_jb M_bb^-1 g_b``, is zero). The joint-limit stage plans with the joints' own dynamics,
    which a free base changes: it is off (``joint-limits on`` is refused)."""
    joint = next(j for j in model.joints if j.type is JointType.FLOATING)
    where = ", ".join(model.sources) or "<model>"
    if controller not in FLOATING_CONTROLLERS:
        raise UsageError(
            f"{where}: joint '{joint.name}': the controller {controller!r} does not support a floating base on the "
            f"sim target; the controllers {', '.join(FLOATING_CONTROLLERS)} do (they act on the joints)"
        )
    out = dict(options or {})
    if controller == "pd":
        if out.get("joint-limits", "off") in (True, "on"):
            raise UsageError(
                f"{where}: joint '{joint.name}': --joint-limits on: the joint-limit stage does not support a "
                "floating base (it plans with the dynamics of a fixed base); it is off for floating models"
            )
        out["joint-limits"] = "off"
    return out


#: The targets whose code can use a float library: the print main converts at the solver call; the
#: others' robot interfaces and loops exchange double arrays with the solvers.
FLOAT_TARGETS = ("print",)


def check_precision(target: str, precision: str) -> None:
    """A :class:`UsageError` unless ``target`` supports the scalar type ``precision``."""
    precision_of(precision)
    if precision != "double" and target not in FLOAT_TARGETS:
        raise UsageError(
            f"--precision {precision}: the {target} target runs on double precision only "
            f"(use --target {' or '.join(FLOAT_TARGETS)} for a {precision} solvers library)"
        )


def generate_project(
    model: RobotModel,
    solver: str = "rne",
    target: str = "print",
    out_dir: Path | str = "exsce-out",
    **options: Any,
) -> list[Path]:
    """Write a self-contained CMake project for ``target`` into ``out_dir``.

    The files are those of :func:`project_files` (same options), generated in memory
    first and then written by :func:`exsce.output.write_tree`: a failure leaves
    ``out_dir`` as it was, and a regeneration removes the files an earlier generation
    wrote there that are not generated now. Returns the written paths (sorted).
    """
    return write_tree(out_dir, project_files(model, solver, target, **options))


def project_files(
    model: RobotModel,
    solver: str = "rne",
    target: str = "print",
    *,
    gravity: Sequence[float] = DEFAULT_GRAVITY,
    end_frame: str | None = None,
    prefix: str | None = None,
    solvers: Sequence[str] | None = None,
    trig: str = "batch",
    controller: str = "gravity",
    controller_options: dict | None = None,
    sim: SimOptions | None = None,
    plugins: PluginSet | None = None,
    precision: str = "double",
    fold_params: bool = False,
    shape: str | Mapping[str, str] = "auto",
    gripper: GripperSpec | None = None,
) -> dict[str, str]:
    """The files of a self-contained CMake project for ``target`` (relative path -> text).

    The project has a static library ``<prefix>_solvers`` (alias
    ``exsce::<prefix>_solvers``) with ``solvers`` (default: all built-in solvers; the
    selected ``solver`` is always included), the header ``include/<prefix>_solvers.h``,
    the IR and JSON-LD of each algorithm under ``ir/``, and

    * for the print target a ``main.c`` that runs ``solver`` on joint states read from stdin;
    * for the sim target the controller ``controller`` (see
      :mod:`exsce.synth.controllers`; ``controller_options`` e.g. ``{"kp": 50}``) as
      ``<prefix>_controller``, the simulated robot ``robif_sim.[ch]`` and a ``main.c``
      running the closed loop (``sim``: its defaults, :class:`SimOptions`);
      ``plugins`` (:func:`exsce.codegen.plugins.load_plugins`) add steps to the controller
      and code to the loop.

    ``trig``: ``"batch"`` (default, one vectorizable
    ``exsce_sincos_n`` for all joint angles) or ``"libm"`` (``sin``/``cos``).
    ``precision``: ``"double"`` (default) or ``"float"``, the scalar type of the library (the
    print target's main converts its double input and output at the call; only it supports float).
    ``fold_params``: the controller's parameters become constants (faster; ``main --param``
    then refuses). ``shape``: the built-in solvers' code shape (see :func:`generate_sources`).
    ``gripper`` (sim target): the robot's parallel-jaw gripper (:class:`exsce.model.gripper.GripperSpec`, e.g.
    :func:`exsce.env.world.tools.gripper_spec`); the library gets the gripper stage ``<prefix>_gripper.[ch]``
    (:mod:`exsce.codegen.gripper`) and main runs it (``--gripper``, targets/sim/README.md).

    Projects with a controller also get the trajectory module ``<prefix>_trajectory.[ch]``
    (:mod:`exsce.codegen.trajectory`) in the library.
    """
    if target not in TARGETS:
        raise UsageError(f"unknown target {target!r} (choose from {', '.join(TARGETS)})")
    if gripper is not None and target != "sim":
        raise UsageError(f"a gripper is controlled on the sim and mujoco targets, not on {target}")
    check_precision(target, precision)
    free: GeneratedSources | None = None
    if target == "sim" and model.is_floating:
        from exsce.model.floating import joints_view

        controller_options = floating_controller_options(model, controller, controller_options)
        free = generate_sources(
            model, ["aba"], prefix=f"{prefix or model_prefix(model)}_free", gravity=gravity, trig=trig, shape=shape
        )
        model, gravity = joints_view(model), (0.0, 0.0, 0.0)
    if target == "print" and solver not in ("fpk", "rne", "gravity"):
        raise UsageError(f"the print target supports the solvers fpk, rne and gravity, not {solver!r}")
    chosen = list(solvers) if solvers is not None else list(SOLVERS)
    if solver not in chosen:
        chosen.append(solver)
    if model.dof == 0:
        raise UsageError("the model has no movable joint: nothing to solve")
    if end_frame is None and solver == "fpk":
        end_frame = default_end_frame(model)
    # ABA is undefined when the mass matrix is singular: left out of the default library
    # (the load warning says so), an error when the target or the caller needs it.
    from exsce.synth.solvers import NEEDS_REGULAR_MASS_MATRIX, solvers_defined_for

    needs = [s for s in (solvers or ()) if s in NEEDS_REGULAR_MASS_MATRIX]
    required_by = "the sim and kinova_gen3 targets need it (they simulate with ABA)" if target == "sim" else None
    if needs:
        required_by = f"the solver {needs[0]} was requested"
    chosen = solvers_defined_for(model, chosen, required_by)
    extra = []
    if target == "sim":
        from exsce.synth.controllers import synthesize_controller

        if "aba" not in chosen:
            chosen.append("aba")
        if "rne" not in chosen:  # the trajectory module's effort check
            chosen.append("rne")
        if "crba" not in chosen:  # the joint-limit stage's hybrid dynamics
            chosen.append("crba")
        options = {"gravity": list(gravity), "step": (sim or SimOptions()).step, **(controller_options or {})}
        if end_frame is not None:
            options.setdefault("end-frame", end_frame)
        extra.append(
            synthesize_controller(
                model,
                controller,
                options,
                prefix=prefix or model_prefix(model),
                transform=plugins.apply if plugins is not None else None,
            )
        )
    elif plugins is not None and (plugins.steps or plugins.hooks):
        raise UsageError("plugins add steps to the controller and code to the control loop: use --target sim")
    gen = generate_sources(
        model,
        chosen,
        prefix=prefix,
        gravity=gravity,
        end_frame=end_frame,
        trig=trig,
        algorithms=extra,
        precision=precision,
        fold_params=fold_params,
        shape=shape,
    )
    files = gen.files()
    if target == "sim":
        columns = GRIPPER_COLUMNS if gripper is not None else ()
        files.update(trajectory_files(model, gen.prefix, gen.header_name, columns, GRIPPER_COLUMNS_DOC))
        files.update(joint_limit_files(model, extra[0], gen.prefix, gen.header_name))
        if gripper is not None:
            files.update(gripper_files(model, gripper, gen.prefix, gen.header_name))
    if target == "print":
        files["main.c"] = _print_main(model, gen, solver, precision)
        main_sources, run_hint = "main.c", "./build/main < states.txt"
    else:
        hooks: list[str] = []
        if plugins is not None:
            hooks = plugins.render_hooks(
                dof=model.dof, joints=[j.name for j in model.movable_joints()], prefix=gen.prefix
            )
        if free is not None:
            files.update(free.files())
        files.update(_sim_files(model, gen, controller, sim or SimOptions(), hooks, fold_params, free, gripper))
        main_sources, run_hint = "main.c robif_sim.c", "./build/main --duration 5"
    library = f"{gen.prefix}_solvers"
    files["CMakeLists.txt"] = _env.get_template("CMakeLists.txt.j2").render(
        version=__version__,
        model=model.name,
        library=library,
        macro=gen.prefix.upper(),
        header=gen.header_name,
        sources=sorted(k.removeprefix("src/") for k in files if k.startswith("src/") and k.endswith(".c")),
        target=target,
        main_sources=main_sources,
        run_hint=run_hint,
    )
    return files
