"""The ``exsce-gen`` command line.

Every user mistake (missing file, bad JSON, invalid model, bad option) ends with a
short message on standard error and exit status 2, never a traceback, and no output
file is left half-written.
"""

from __future__ import annotations

import argparse
import json
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from exsce import __version__
from exsce.cli_support import run_command
from exsce.errors import Severity, UsageError
from exsce.model import LoadResult, load_model
from exsce.model.api import load_documents

if TYPE_CHECKING:
    from exsce.codegen.plugins import PluginSet


def _add_model_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "model",
        nargs="*",
        type=Path,
        metavar="MODEL_FILE",
        help="JSON-LD files composing one model (default: the embedded Kinova Gen3 7-DoF)",
    )
    p.add_argument("--urdf", type=Path, metavar="FILE", help="read the model from a URDF file instead")
    p.add_argument("--root", metavar="BODY_OR_FRAME", help="root body or frame (default: the one root of the tree)")
    p.add_argument(
        "--strict", action="store_true", help="treat warnings (e.g. terms used without their context) as errors"
    )
    p.add_argument(
        "--allow-reflections",
        action="store_true",
        help="accept direction cosines with determinant -1 (as in the comp-rob2b tutorial) with a warning",
    )
    p.add_argument(
        "--allow-nonphysical-inertia",
        action="store_true",
        help="accept inertias whose principal moments break the triangle inequality (as in some public URDFs)",
    )
    p.add_argument(
        "--snap-angles",
        type=float,
        metavar="RAD",
        help="URDF only: replace origin angles within RAD of a multiple of pi/2 by that multiple",
    )
    p.add_argument(
        "--floating-base",
        action="store_true",
        help="put the model on a free-flyer: a massless root body 'world' and a floating joint 'root_joint' to "
        "the old root (q: position, quaternion x y z w; see docs/floating-base.md)",
    )
    p.add_argument(
        "--planar-base",
        action="store_true",
        help="put the model on a mobile base: joints base_x, base_y (prismatic) and base_yaw (revolute z) from a "
        "root body 'world' to the old root (q: x y yaw first; see docs/floating-base.md, Mobile bases)",
    )
    p.add_argument(
        "--mimic",
        choices=("constraint", "independent"),
        default="constraint",
        help="URDF <mimic> joints: follow their master's coordinate (default), or each its own coordinate",
    )
    p.add_argument(
        "--package-path",
        type=Path,
        action="append",
        metavar="DIR",
        help="URDF only: a folder holding ROS packages, for package:// mesh names (repeatable; searched before "
        "$ROS_PACKAGE_PATH); meshes are needed only by the mujoco target's MJCF",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")


def _load(args: argparse.Namespace, graph: bool = False) -> LoadResult:
    """The model the arguments name. ``graph``: a URDF goes through its JSON-LD graph and the SHACL shapes
    (what ``validate`` runs); otherwise it reaches the index directly (the same model, faster)."""
    if args.snap_angles is not None and args.urdf is None:
        raise UsageError("--snap-angles applies to --urdf input only")
    result = load_model(
        files=args.model,
        urdf=args.urdf,
        root=args.root,
        strict=args.strict,
        snap=args.snap_angles,
        allow_reflections=args.allow_reflections,
        allow_nonphysical_inertia=args.allow_nonphysical_inertia,
        floating_base=args.floating_base,
        mimic=args.mimic,
        package_path=args.package_path or (),
        planar_base=args.planar_base,
        shapes=True if graph and args.urdf is not None else None,
    )
    if not args.quiet:
        for w in result.warnings:
            print(w.render(), file=sys.stderr)
    return result


def _write_file(path: Path, data: str | bytes) -> None:
    """Write a user-named output file atomically (see :func:`exsce.output.write_file`)."""
    from exsce.output import write_file  # imported here: validate/inspect stay quick to start

    write_file(path, data)


def cmd_validate(args: argparse.Namespace) -> int:
    """Load and validate (a URDF through its JSON-LD graph and the SHACL shapes); print a one-line verdict."""
    result = _load(args, graph=True)
    m = result.model
    warnings = sum(1 for w in result.warnings if w.severity is Severity.WARNING)
    special = (["floating base, nq " + str(m.nq)] if m.is_floating else []) + (
        [f"{len(m.mimic_joints())} mimic joints"] if m.mimic_joints() else []
    )
    print(
        f"valid: {m.name}: {m.dof} DoF{' (' + ', '.join(special) + ')' if special else ''}, {len(m.bodies)} bodies, "
        f"{len(m.joints)} joints" + (f" ({warnings} warnings)" if warnings else "")
    )
    return 0


def cmd_inspect(args: argparse.Namespace) -> int:
    """Summarize the model as text or JSON; optionally draw the tree."""
    from exsce.model.describe import model_summary, model_to_dot, model_to_json  # here: generate does not need it

    result = _load(args)
    if args.dot:
        _write_file(args.dot, model_to_dot(result.model))
    if args.svg:
        _write_svg(args.svg, model_to_dot(result.model))
    if args.json:
        print(json.dumps(model_to_json(result.model), indent=2))
    else:
        print(model_summary(result.model))
    return 0


def _write_svg(path: Path, dot: str) -> None:
    import subprocess  # imported here: only --svg runs a program

    exe = shutil.which("dot")
    if exe is None:
        raise UsageError("--svg needs Graphviz's 'dot' program (e.g. apt-get install graphviz); use --dot FILE instead")
    proc = subprocess.run([exe, "-Tsvg"], input=dot, capture_output=True, text=True, check=False)
    if proc.returncode != 0:
        raise UsageError(f"dot failed: {proc.stderr.strip()}")
    _write_file(path, proc.stdout)


def cmd_import_urdf(args: argparse.Namespace) -> int:
    """Convert a URDF file to a JSON-LD model in the comp-rob2b vocabulary."""
    from exsce.model.jsonld_export import dumps, model_to_jsonld
    from exsce.model.urdf import read_urdf

    imported = read_urdf(
        args.urdf_file,
        namespace=args.namespace,
        snap=args.snap_angles,
        allow_nonphysical_inertia=args.allow_nonphysical_inertia,
    )
    model = imported.model
    if args.mimic == "independent":
        from exsce.model.floating import independent_mimic_warnings, with_independent_mimic

        imported.warnings += independent_mimic_warnings(model, lambda j: (str(args.urdf_file), f"joint '{j.name}'"))
        model = with_independent_mimic(model)
    if args.floating_base and args.planar_base:
        raise UsageError("--planar-base and --floating-base cannot go together")
    if args.floating_base:
        from exsce.model.floating import with_floating_base

        model = with_floating_base(model)
    if args.planar_base:
        from exsce.model.planar import with_planar_base

        model = with_planar_base(model)
    imported.model = model
    document = model_to_jsonld(model, imported.namespace, label=args.label or imported.label)
    # What is written must load back: validate it through the normal JSON-LD path first.
    load_documents([(str(args.urdf_file), document)], allow_nonphysical_inertia=args.allow_nonphysical_inertia)
    if not args.quiet:
        for w in imported.warnings:
            print(w.render(), file=sys.stderr)
    _write_file(args.output, dumps(document))
    m = imported.model
    print(f"wrote {args.output}: {m.name}: {m.dof} DoF, {len(m.bodies)} bodies, {len(m.joints)} joints")
    return 0


CONTROLLER_OPTIONS = (
    "controller",
    "kp",
    "kd",
    "q_target",
    "max_force",
    "max_velocity",
    "max_moment",
    "joint_limits",
)
SIM_ONLY = ("duration", "step", "q0", "qd0", "log")
#: Who takes mimic joints and floating bases (the hint of the other targets' refusal).
SIM_SUPPORTED_BY = (
    "the sim and mujoco targets (controllers gravity, pd, zero), the print target and the library "
    "(generate_sources) support them"
)


def _controller_options(args: argparse.Namespace) -> dict:
    options: dict = {}
    for key, name in (("kp", "kp"), ("kd", "kd"), ("q_target", "target")):
        v = getattr(args, key)
        if v is not None:
            options[name] = v[0] if len(v) == 1 and name != "target" else v
    if args.max_force is not None:
        options["max-force"] = args.max_force
    if args.max_velocity is not None:
        options["max-velocity"] = args.max_velocity
    if args.max_moment is not None:
        options["max-moment"] = args.max_moment
    if args.joint_limits is not None:
        options["joint-limits"] = args.joint_limits
    return options


def cmd_generate(args: argparse.Namespace) -> int:
    """Synthesize solvers and write a CMake project for a target."""
    from exsce.codegen import generate_project
    from exsce.codegen.plugins import load_plugins
    from exsce.codegen.project import SimOptions
    from exsce.synth.controllers import CONTROLLERS

    if args.target != "mujoco" and (args.world is not None or args.mjcf is not None):
        raise UsageError("--world, --mjcf: only for --target mujoco")
    if args.target not in ("sim", "mujoco"):
        given = [f"--{k.replace('_', '-')}" for k in SIM_ONLY if getattr(args, k) is not None]
        if args.target == "print":
            given += [f"--{k.replace('_', '-')}" for k in CONTROLLER_OPTIONS if getattr(args, k) is not None]
        if args.plugin:
            given.append("--plugin")
        if given:
            where = "--target sim or mujoco" if args.target == "kinova_gen3" else "--target sim, mujoco or kinova_gen3"
            raise UsageError(f"{', '.join(given)}: only for {where}")
    from exsce.codegen.project import check_precision

    check_precision(args.target, args.precision)
    from exsce.codegen.shapes import parse_shape

    shape = parse_shape(args.code_shape)
    if shape != "auto" and args.target not in ("print", "sim"):
        raise UsageError("--code-shape: only for --target print or sim (the other targets use auto)")
    plugins = load_plugins(args.plugin or [])
    if args.world is not None and (args.model or args.urdf is not None):
        raise UsageError("--world names the robot: give no model files or --urdf with it")
    result = _load(args)
    out = args.output
    if out.exists() and not out.is_dir():
        raise UsageError(f"{out}: exists and is not a directory")
    m = result.model
    if args.target != "print":
        from exsce.model.floating import require_supported

        require_supported(
            m,
            f"the {args.target} target",
            allow_mimic=args.target in ("sim", "mujoco"),
            allow_floating=args.target in ("sim", "mujoco"),
            supported_by=SIM_SUPPORTED_BY,
        )
    controller = args.controller or "gravity"
    if controller not in CONTROLLERS:
        raise UsageError(f"unknown controller {controller!r} (choose from {', '.join(sorted(CONTROLLERS))})")
    if args.fold_params and args.target not in ("sim", "mujoco"):
        raise UsageError("--fold-params: only for --target sim or mujoco")
    if args.target == "kinova_gen3":
        from exsce.codegen.kinova_gen3 import generate_kinova_gen3_project

        paths = generate_kinova_gen3_project(
            m,
            out,
            gravity=tuple(args.gravity),
            trig=args.trig,
            controller=controller,
            controller_options=_controller_options(args),
        )
        law = "controller" if args.controller else "gravity"
        what = f"{m.name} ({m.dof} DoF, controller {controller}, target kinova_gen3)"
        print(f"generated {len(paths)} files for {what} in {out}")
        print("next:")
        print(f"  cmake -S {out} -B {out}/build && cmake --build {out}/build")
        print("  exsce-hil up --pty-link ./exsce-gen3-tty &    # mock Gen3 and HIL bridge")
        # the mock is lock-step (one 1 ms step per command frame, faster than real time when free
        # running): a controller's set-point then runs on robot time, not held to the wall clock
        clock = " --setpoint-clock robot" if args.controller else ""
        device = "--device ./exsce-gen3-tty"
        print(f"  {out}/build/main --config {out}/robot.conf {device} --law {law}{clock} --cycles 5000")
        if args.controller:
            print("  (on a real arm drop --setpoint-clock robot: its default holds q* behind the wall clock)")
        return 0
    if args.target == "mujoco":
        return _generate_mujoco(args, result, out, controller, plugins)
    sim = SimOptions()
    for key in ("duration", "step", "q0", "qd0", "log"):
        if getattr(args, key) is not None:
            setattr(sim, key, getattr(args, key))
    paths = generate_project(
        m,
        args.solver,
        args.target,
        out,
        gravity=tuple(args.gravity),
        end_frame=args.end_frame,
        trig=args.trig,
        controller=controller,
        controller_options=_controller_options(args),
        sim=sim,
        plugins=plugins,
        precision=args.precision,
        fold_params=args.fold_params,
        shape=shape,
    )
    if args.target == "sim":
        dofs = f"{m.dof - 6} joints on a floating base, nv {m.nv}" if m.is_floating else f"{m.dof} DoF"
        what = f"{m.name} ({dofs}, controller {controller}, target sim)"
    else:
        what = f"{m.name} ({m.dof} DoF, solver {args.solver}, target {args.target})"
    print(f"generated {len(paths)} files for {what} in {out}")
    print("next:")
    print(f"  cmake -S {out} -B {out}/build && cmake --build {out}/build && {out}/build/main")
    return 0


def _generate_mujoco(
    args: argparse.Namespace, result: LoadResult, out: Path, controller: str, plugins: PluginSet
) -> int:
    """``--target mujoco``: the world's MJCF (or the robot alone), checked with MuJoCo, then the project."""
    from exsce.codegen.mujoco import MujocoOptions, mujoco_project_files
    from exsce.output import write_tree
    from exsce.synth import DEFAULT_GRAVITY

    if tuple(args.gravity) != tuple(DEFAULT_GRAVITY):
        raise UsageError("--gravity: the mujoco target takes gravity from the MJCF (<option gravity>)")
    opts = MujocoOptions()
    for key in SIM_ONLY:
        if getattr(args, key) is not None:
            setattr(opts, key, getattr(args, key))
    files, world = mujoco_project_files(
        result.model,
        world=args.world,
        mjcf=args.mjcf,
        trig=args.trig,
        controller=controller,
        controller_options=_controller_options(args),
        options=opts,
        plugins=plugins,
        fold_params=args.fold_params,
        geometry=result.geometry,
        end_frame=args.end_frame,
    )
    paths = write_tree(out, files)
    m = world.model
    dofs = f"{m.dof - 6} joints on a floating base, nv {m.nv}" if m.is_floating else f"{m.dof} DoF"
    print(
        f"generated {len(paths)} files for {m.name} ({dofs}, controller {controller}, target mujoco, "
        f"world: {world.source}) in {out}"
    )
    print("next:")
    print(f"  cmake -S {out} -B {out}/build && cmake --build {out}/build && {out}/build/main")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    """Draw the joint trajectories and torques of a sim log (CSV) into an image."""
    from exsce.plot import plot_log

    rows = plot_log(args.log, args.output)
    print(f"wrote {args.output}: {rows} samples")
    return 0


def cmd_cmake_module(args: argparse.Namespace) -> int:
    """Print the path of the shipped ExsceGenerate.cmake (for include() in your project)."""
    from exsce.cmake import module_path

    print(module_path())
    return 0


COMMANDS = ("validate", "inspect", "import-urdf", "generate", "plot", "cmake-module")


def build_parser() -> argparse.ArgumentParser:
    """The argument parser of ``exsce-gen``."""
    parser = argparse.ArgumentParser(  # exits 2 with a one-paragraph usage error
        prog="exsce-gen",
        description=(
            "exsce-gen: composable robot models (JSON-LD, comp-rob2b vocabulary) or URDF in; "
            "validated kinematic trees and fast dependency-free C99 solvers out. "
            "Without model files every command uses the embedded Kinova Gen3 7-DoF."
        ),
    )
    parser.add_argument("--version", action="version", version=f"exsce-gen {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")

    p = sub.add_parser("validate", help="check a model; exit 0 when valid, 2 with the problems when not")
    _add_model_arguments(p)
    p.set_defaults(func=cmd_validate)

    p = sub.add_parser(
        "inspect",
        help="summarize a model: root, bodies, joints with limits (rad, rad/s, N·m; m, m/s, N for prismatic), DoF, "
        "the mass the joints move (JSON total_mass = moving_mass) and the mass fixed to the root (base_mass)",
    )
    _add_model_arguments(p)
    p.add_argument("--json", action="store_true", help="print a JSON object instead of text")
    p.add_argument("--dot", type=Path, metavar="FILE", help="also draw the kinematic tree as Graphviz DOT")
    p.add_argument("--svg", type=Path, metavar="FILE", help="also draw the kinematic tree as SVG (needs Graphviz)")
    p.set_defaults(func=cmd_inspect)

    p = sub.add_parser("import-urdf", help="convert a URDF file to a JSON-LD model (comp-rob2b vocabulary)")
    p.add_argument("urdf_file", type=Path, metavar="URDF_FILE")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="FILE", help="JSON-LD file to write")
    p.add_argument("--namespace", metavar="IRI", help="namespace of the robot's IRIs (default: urn:exsce:robot:NAME:)")
    p.add_argument("--snap-angles", type=float, metavar="RAD", help="snap origin angles near multiples of pi/2")
    p.add_argument("--label", help="robot name recorded in the model (default: the URDF robot name)")
    p.add_argument(
        "--allow-nonphysical-inertia", action="store_true", help="accept inertias that break the triangle inequality"
    )
    p.add_argument(
        "--floating-base",
        action="store_true",
        help="write the model on a free-flyer (root body 'world', FloatingJoint 'root_joint')",
    )
    p.add_argument(
        "--planar-base",
        action="store_true",
        help="write the model on a mobile base (root body 'world', joints base_x, base_y, base_yaw)",
    )
    p.add_argument(
        "--mimic",
        choices=("constraint", "independent"),
        default="constraint",
        help="<mimic> joints: written as JointMimic constraints (default), or each with its own coordinate",
    )
    p.add_argument("-q", "--quiet", action="store_true", help="do not print warnings")
    p.set_defaults(func=cmd_import_urdf)

    p = sub.add_parser(
        "cmake-module",
        help="print the path of ExsceGenerate.cmake: include() it to call exsce_generate() in your CMake project",
    )
    p.set_defaults(func=cmd_cmake_module)

    from exsce.codegen import TARGETS
    from exsce.synth import DEFAULT_GRAVITY

    p = sub.add_parser(
        "generate",
        help="synthesize solvers and write a C99 CMake project for a target (short form: exsce-gen --target T ...)",
    )
    _add_model_arguments(p)
    p.add_argument(
        "--target",
        required=True,
        choices=(*TARGETS, "kinova_gen3", "mujoco"),
        help="robot interface the program runs against",
    )
    p.add_argument(
        "--solver",
        default="rne",
        choices=("rne", "fpk", "gravity"),
        help="solver the program runs (default rne); the library holds every built-in solver",
    )
    p.add_argument("-o", "--output", type=Path, default=Path("exsce-out"), metavar="DIR", help="default: exsce-out")
    p.add_argument(
        "--gravity",
        type=float,
        nargs=3,
        default=DEFAULT_GRAVITY,
        metavar=("GX", "GY", "GZ"),
        help="gravity in the root frame, m/s^2 (default 0 0 -9.81)",
    )
    p.add_argument("--end-frame", metavar="FRAME", help="frame whose pose fpk reports (default: the last body's frame)")
    p.add_argument(
        "--trig",
        choices=("batch", "libm"),
        default="batch",
        help="sin/cos of the joint angles: one vectorizable batch (default) or libm calls",
    )
    p.add_argument(
        "--precision",
        choices=("double", "float"),
        default="double",
        help="scalar type of the generated solvers (default double); float: for MCUs with a single-precision "
        "FPU, print target only (see docs/precision.md)",
    )
    p.add_argument(
        "--code-shape",
        default="auto",
        metavar="SHAPE",
        help="code shape of the solvers: auto (default: per solver and size), unrolled (straight-line), "
        "compact (loops over model tables), or SOLVER=SHAPE,... (see docs/code-shapes.md)",
    )
    p.add_argument(
        "--plugin",
        action="append",
        type=Path,
        metavar="PATH",
        help="sim target: Python file whose register(api) adds steps, operators, controllers, loop code "
        "(repeatable; see exsce.codegen.plugins)",
    )
    s = p.add_argument_group("sim and kinova_gen3 targets: controller (its generation-time defaults)")
    s.add_argument(
        "--controller",
        metavar="NAME",
        help="gravity (default), pd, cartesian-damping, zero, or one a plugin adds",
    )
    s.add_argument("--kp", type=float, nargs="+", metavar="KP", help="pd: stiffness, one value or one per joint")
    s.add_argument("--kd", type=float, nargs="+", metavar="KD", help="pd: damping, one value or one per joint")
    s.add_argument(
        "--q-target", type=float, nargs="+", metavar="Q", help="pd: target positions (default: model defaults)"
    )
    s.add_argument(
        "--fold-params",
        action="store_true",
        help="sim and mujoco: fold the controller's parameters (gains) into its code as constants (faster; "
        "main --param then refuses)",
    )
    s.add_argument(
        "--max-force",
        type=float,
        metavar="N",
        help="cartesian-damping: force at max velocity (default 2); cartesian-impedance: force limit (default 15)",
    )
    s.add_argument(
        "--max-moment", type=float, metavar="NM", help="cartesian-impedance: moment limit in N·m (default 3)"
    )
    s.add_argument("--max-velocity", type=float, metavar="M_S", help="cartesian-damping: m/s (default 0.1)")
    s.add_argument(
        "--joint-limits",
        choices=("on", "off"),
        help="pd, cartesian-damping, cartesian-impedance: the joint-limit stage that keeps |qd|, q and tau "
        "within the model's limits (default on; targets/sim/README.md)",
    )
    s = p.add_argument_group("mujoco target: the world (default: the robot alone on a ground plane)")
    s.add_argument(
        "--world", type=Path, metavar="WORLD_FILE", help="world file (exsce-env world): plan, objects, robot"
    )
    s.add_argument("--mjcf", type=Path, metavar="FILE", help="a self-contained MJCF world holding the robot's joints")
    s = p.add_argument_group("sim and mujoco targets: defaults of ./main (which can override them)")
    s.add_argument("--duration", type=float, metavar="S", help="simulated time, s (default 5)")
    s.add_argument("--step", type=float, metavar="S", help="integration step, s (default 0.001)")
    s.add_argument("--q0", type=float, nargs="+", metavar="Q", help="initial positions (default: model defaults)")
    s.add_argument("--qd0", type=float, nargs="+", metavar="QD", help="initial velocities (default 0)")
    s.add_argument("--log", metavar="PATH", help="CSV log path written by main (default sim_log.csv)")
    p.set_defaults(func=cmd_generate)

    p = sub.add_parser("plot", help="draw joint trajectories and torques of a sim log (CSV) as an image")
    p.add_argument("log", type=Path, metavar="LOG_CSV")
    p.add_argument("-o", "--output", type=Path, required=True, metavar="IMAGE", help="e.g. plot.png (or .svg, .pdf)")
    p.set_defaults(func=cmd_plot)
    return parser


def _with_command(argv: list[str]) -> list[str]:
    """``exsce-gen --target T ...`` is short for ``exsce-gen generate --target T ...``."""
    has_command = any(a in COMMANDS for a in argv if not a.startswith("-"))
    wants_target = any(a == "--target" or a.startswith("--target=") for a in argv)
    return ["generate", *argv] if wants_target and not has_command else argv


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``exsce-gen``; returns the exit status."""
    return run_command("exsce-gen", build_parser(), _with_command(list(sys.argv[1:] if argv is None else argv)))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
