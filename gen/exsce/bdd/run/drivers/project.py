"""The built target of a scenario: the world's robot + one controller of the binding → a cached CMake build.

Shared by every driver: :func:`built_target` generates the project files in memory (sim:
:func:`exsce.codegen.project.project_files`; mujoco: :func:`exsce.codegen.mujoco.mujoco_project_files`
of the world file; kinova_gen3: the gen3 driver passes its own files to :func:`cached_build`) and
hands them to :func:`exsce.bdd.run.cache.cached_project`, whose key covers every generated file,
the target and the build settings (compiler and CMake versions). A cache hit compiles nothing.
A second index, ``<cache_dir>/<target>/inputs/<key of the inputs>`` (the robot model, mount, q0,
controller and options, step, the MJCF text and its mesh files for mujoco, the exsce sources and templates, the
build settings), names the build those inputs gave, so a warm job skips generation as well.

Controller options come from the binding's ``controllers`` entry (``{"controller": "pd", "kp": 20}``):
keys may be written with ``_`` or ``-`` (``max_force`` = ``max-force``), ``null`` values mean the
default, unknown keys of a built-in controller are an error. Unless given, the gains of ``pd`` are
derived at (``target``) and the posture of ``cartesian-impedance`` is (``posture``) the world's q0.
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
import shutil
import subprocess
from collections.abc import Callable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exsce.bdd.run.cache import BUILD_MARKER, BuildInfo, cached_project, cmake_build
from exsce.bdd.run.recording import DriverSetup
from exsce.errors import UsageError
from exsce.model.base_pose import initial_state
from exsce.output import name_problem, replace_file

#: The options each built-in controller reads (exsce.synth.controllers, exsce.synth.cartesian);
#: a controller not listed here (a plugin's) gets its options unchecked.
CONTROLLER_OPTIONS: dict[str, frozenset[str]] = {
    "gravity": frozenset(),
    "zero": frozenset(),
    "pd": frozenset({"kp", "kd", "target", "feedforward", "joint-limits"}),
    "cartesian-damping": frozenset({"max-force", "max-velocity", "end-frame", "joint-limits"}),
    "cartesian-impedance": frozenset(
        {"max-force", "max-moment", "lambda", "posture", "target", "feedforward", "end-frame", "joint-limits"}
        | {"k-lin", "d-lin", "k-ang", "d-ang", "k-ns", "d-ns"}
    ),
}
#: The solvers of a scenario build besides the controller (the sim loop adds aba and rne; fpk lets main
#: stop a reach at its goal, ``--pose-tol``): fewer sources than the default library, a faster cold build.
SOLVERS = ("gravity", "fpk")
#: Set by the driver from the world and the setup, never by the binding.
RESERVED_OPTIONS = frozenset({"gravity", "step"})
#: Options of ``main`` rather than of the generator (no rebuild when they change), per controller that reads
#: them: the Cartesian set-point ramp (targets/sim/README.md, "Pose ramp"), with their lower bounds
#: (``pose-speed`` 0 = no ramp: the old step to the goal; ``pose-angular-speed`` > 0).
RUNTIME_OPTIONS: dict[str, dict[str, tuple[float, bool]]] = {
    "cartesian-impedance": {"pose-speed": (0.0, True), "pose-angular-speed": (0.0, False)},
}


@dataclass(frozen=True)
class ControllerChoice:
    """A binding's controller entry, checked: the controller's name and its generation options."""

    key: str
    name: str
    options: dict[str, Any]
    runtime: dict[str, float] = dataclasses.field(default_factory=dict)  # main's options, e.g. pose-speed


def controller_choice(setup: DriverSetup, key: str, q0: list[float]) -> ControllerChoice:
    """The controller ``key`` of ``setup.controllers``, checked (one :class:`UsageError` listing every problem)."""
    from exsce.synth.controllers import CONTROLLERS

    where = "binding: controllers"
    if key not in setup.controllers:
        known = ", ".join(sorted(setup.controllers)) or "none"
        raise UsageError(f"{where}: no controller {key!r} in the binding (it has {known})")
    entry = dict(setup.controllers[key])
    name = entry.pop("controller", None)
    if not isinstance(name, str) or name not in CONTROLLERS:
        raise UsageError(
            f"{where}.{key}.controller: unknown controller {name!r} (choose from {', '.join(sorted(CONTROLLERS))})"
        )
    options: dict[str, Any] = {}
    runtime: dict[str, float] = {}
    problems = []
    allowed = CONTROLLER_OPTIONS.get(name)
    runtime_allowed = RUNTIME_OPTIONS.get(name, {})
    for raw, value in entry.items():
        opt = str(raw).replace("_", "-")
        if opt == "q-target":
            opt = "target"
        if opt in runtime_allowed:
            if value is None:
                continue
            low, inclusive = runtime_allowed[opt]
            number = float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan
            if not math.isfinite(number) or not (number >= low if inclusive else number > low):
                relation = ">=" if inclusive else ">"
                problems.append(f"{where}.{key}.{raw}: must be a number {relation} {low:g}, not {json.dumps(value)}")
            else:
                runtime[opt] = number
        elif opt in RESERVED_OPTIONS:
            problems.append(f"{where}.{key}: option {raw!r} is set by the driver (from the world), not the binding")
        elif allowed is not None and opt not in allowed:
            problems.append(
                f"{where}.{key}: controller {name!r} has no option {raw!r}"
                f" (it has {', '.join(sorted(allowed | set(runtime_allowed))) or 'none'})"
            )
        elif value is not None:
            options[opt] = value
    if problems:
        raise UsageError("\n".join(problems))
    if setup.end_frame is not None and allowed is not None and "end-frame" in allowed:
        options.setdefault("end-frame", setup.end_frame)
    if name == "pd":
        options.setdefault("target", list(q0))
    elif name == "cartesian-impedance":
        options.setdefault("posture", options.pop("target", list(q0)))
    return ControllerChoice(key, name, options, runtime)


def robot_refusal(model: Any, controller: str) -> str | None:
    """Why the controller ``controller`` cannot drive ``model`` (its floating base, its mimic joints), else None:
    a behaviour that needs it cannot apply to this robot."""
    from exsce.codegen.project import FLOATING_CONTROLLERS
    from exsce.synth.controllers import MIMIC_CONTROLLERS

    if model.is_floating and controller not in FLOATING_CONTROLLERS:
        return (
            f"the controller {controller!r} does not drive a floating base (robot {model.name}); "
            f"{', '.join(FLOATING_CONTROLLERS)} do (on its joints)"
        )
    mimic = [j for j in model.mimic_joints() if j.mimic is not None]
    if mimic and controller not in MIMIC_CONTROLLERS:
        return (
            f"the controller {controller!r} does not drive mimic joints (robot {model.name}: '{mimic[0].name}' "
            f"mimics '{mimic[0].mimic.joint}'); {', '.join(MIMIC_CONTROLLERS)} do, and so does every controller "
            'with "mimic": "independent" in the world\'s robot entry'
        )
    return None


def _first_line(cmd: list[str]) -> str:
    exe = shutil.which(cmd[0])
    if exe is None:
        return "missing"
    try:
        out = subprocess.run([exe, *cmd[1:]], capture_output=True, text=True, timeout=30, check=False).stdout
    except (OSError, subprocess.TimeoutExpired):
        return "unknown"
    return out.strip().splitlines()[0] if out.strip() else "unknown"


@functools.lru_cache(maxsize=1)
def build_settings() -> dict[str, str]:
    """What besides the files decides a build: the C compiler's and CMake's versions."""
    import os

    cc = os.environ.get("CC") or "cc"
    return {"cc": _first_line([cc, "--version"]), "cmake": _first_line(["cmake", "--version"]), "build_type": "Release"}


def cached_build(cache_dir: Path, target: str, files: Mapping[str, str | bytes]) -> BuildInfo:
    """The CMake build of ``files`` under ``cache_dir/target`` (built now with 2 jobs, or found)."""

    def build(folder: Path) -> None:
        cmake_build(folder, "Release", jobs=2)

    return cached_project(cache_dir, target, files, build, build_settings())


@dataclass(frozen=True)
class WorldRobot:
    """The robot of a world file: model, mount (4×4, world ← robot root), the initial positions of the
    coordinates the controllers drive (``q0``: a floating base's left out, a mimic joint has none) and a
    floating base's initial pose in the world (``base0``: position, quaternion x y z w; else None)."""

    model: Any  # RobotModel
    mount: np.ndarray
    q0: list[float]
    world: Any = None  # the loaded exsce.env.world.World
    base0: list[float] | None = None


@functools.lru_cache(maxsize=8)
def _load(path: str, mtime_ns: int) -> Any:
    from exsce.env.world import load_world

    return load_world(Path(path))


def world_robot(world_file: Path) -> WorldRobot:
    """The robot, mount and q0 of ``world_file`` (loaded once per process and file version)."""
    if not Path(world_file).is_file():
        raise UsageError(f"{world_file}: no such world file")
    w = _load(str(Path(world_file).resolve()), Path(world_file).stat().st_mtime_ns)
    mount = np.asarray(w.robot_mount, dtype=float)
    q0, base0 = initial_state(w.robot, mount, w.robot_q0)
    return WorldRobot(w.robot, mount, q0, w, base0)


def target_files(
    setup: DriverSetup, target: str, choice: ControllerChoice, robot: WorldRobot
) -> Mapping[str, str | bytes]:
    """The generated project of ``target`` (in memory) for the world's robot and ``choice``."""
    if not (setup.step > 0.0 and math.isfinite(setup.step)):
        raise UsageError(f"driver: the control step must be > 0, not {setup.step!r}")
    if target == "sim":
        from exsce.codegen.project import SimOptions, project_files

        # a mounted base: gravity in its root frame; a floating base moves in the world (main --base-q0)
        gravity = np.array([0.0, 0.0, -9.81])
        if robot.base0 is None:
            gravity = robot.mount[:3, :3].T @ gravity
        return project_files(
            robot.model,
            "gravity",
            "sim",
            gravity=[float(v) + 0.0 for v in gravity],
            end_frame=setup.end_frame,
            solvers=SOLVERS,
            controller=choice.name,
            controller_options=choice.options,
            sim=SimOptions(duration=1.0, step=setup.step, q0=robot.q0),
        )
    if target == "mujoco":
        from exsce.codegen.mujoco import MujocoOptions, mujoco_project_files

        files, _ = mujoco_project_files(
            robot.model,
            world=Path(setup.world_file),
            controller=choice.name,
            controller_options=choice.options,
            options=MujocoOptions(duration=1.0, step=setup.step),
            solvers=SOLVERS,
            end_frame=setup.end_frame,
        )
        return files
    if target == "kinova_gen3":
        from exsce.codegen.kinova_gen3 import controlled_model

        gripper = getattr(getattr(robot.world, "robot_entry", None), "gripper", None)
        model = controlled_model(robot.model, gripper, robot.q0)
        if model is not robot.model:  # the defaults (pd's target, the posture) of the arm's coordinates
            arm = {j.name for j in model.movable_joints()}
            q0 = [v for j, v in zip(robot.model.movable_joints(), robot.q0, strict=True) if j.name in arm]
            choice = controller_choice(setup, choice.key, q0)
        grip = gripper if model is not robot.model else None
        return kinova_gen3_files(model, choice.name, choice.options, grip, setup.end_frame)
    raise UsageError(f"driver: no project generator for the target {target!r} (sim, mujoco, kinova_gen3)")


def kinova_gen3_files(
    model: Any, controller: str, options: dict[str, Any], gripper: Any = None, end_frame: str | None = None
) -> dict[str, str | bytes]:
    """The kinova_gen3 project of ``model`` and ``controller`` in memory (its generator writes a
    folder: written to a temporary one and read back, the manifest left out)."""
    import tempfile

    from exsce.codegen.kinova_gen3 import generate_kinova_gen3_project
    from exsce.output import MANIFEST

    with tempfile.TemporaryDirectory(prefix="exsce-gen3-") as tmp:
        generate_kinova_gen3_project(
            model, tmp, controller=controller, controller_options=options, gripper=gripper, end_frame=end_frame
        )
        root = Path(tmp)
        paths = [p for p in sorted(root.rglob("*")) if p.is_file() and p.name != MANIFEST]
        return {p.relative_to(root).as_posix(): p.read_bytes() for p in paths}


@functools.lru_cache(maxsize=1)
def _sources_digest() -> str:
    """SHA-256 of exsce's sources and templates (the generators): a changed generator is another input."""
    import exsce
    import exsce.targets

    h = hashlib.sha256()
    for root in [Path(exsce.__file__).parent, *(Path(p) for p in exsce.targets.__path__)]:
        for path in sorted(root.rglob("*")):
            if path.is_file() and "__pycache__" not in path.parts and path.suffix not in (".pyc", ".so"):
                h.update(str(path.relative_to(root)).encode() + b"\0")
                h.update(path.read_bytes())
    return h.hexdigest()


def inputs_key(setup: DriverSetup, target: str, choice: ControllerChoice, robot: WorldRobot) -> str:
    """The key of everything :func:`target_files` generates from (see the module doc)."""
    parts: dict[str, Any] = {
        "target": target,
        "exsce": _sources_digest(),
        "settings": build_settings(),
        "model": repr(dataclasses.replace(robot.model, sources=())),
        "mount": [repr(float(v)) for v in robot.mount.reshape(-1)],
        "q0": [repr(v) for v in robot.q0],
        "controller": choice.name,
        "options": json.dumps(choice.options, sort_keys=True, default=repr),
        "step": repr(float(setup.step)),
        "end_frame": setup.end_frame,
    }
    if target == "mujoco":
        import mujoco

        from exsce.codegen.mujoco import mujoco_paths
        from exsce.env.world.export_mjcf import world_mjcf_files

        files = world_mjcf_files(robot.world)  # the MJCF and its meshes (a changed mesh file is another build)
        parts["mjcf"] = files.text
        parts["assets"] = {name: hashlib.sha256(data).hexdigest() for name, data in sorted(files.assets.items())}
        parts["mujoco"] = [mujoco.__version__, *(str(p) for p in mujoco_paths())]
    return hashlib.sha256(json.dumps(parts, sort_keys=True).encode()).hexdigest()[:24]


def _indexed(cache_dir: Path, target: str, ikey: str) -> BuildInfo | None:
    """The complete build the inputs ``ikey`` gave before, if it is still there."""
    try:
        key = (cache_dir / target / "inputs" / ikey).read_text().strip()
    except (OSError, UnicodeDecodeError):
        return None
    if name_problem(key):  # a damaged index names no folder outside the cache
        return None
    folder = cache_dir / target / key
    if key and (folder / BUILD_MARKER).is_file() and (folder / "build" / "main").is_file():
        return BuildInfo(folder, key, True)
    return None


def _index(cache_dir: Path, target: str, ikey: str, key: str) -> None:
    folder = cache_dir / target / "inputs"
    folder.mkdir(parents=True, exist_ok=True)
    replace_file(folder / ikey, key + "\n")


def built_target(
    setup: DriverSetup,
    target: str,
    controller_key: str,
    files_of: Callable[[DriverSetup, str, ControllerChoice, WorldRobot], Mapping[str, str | bytes]] | None = None,
) -> tuple[BuildInfo, Path]:
    """The cached build of ``target`` running the binding's controller ``controller_key``:
    (the :class:`BuildInfo`, the path of its ``main``). ``files_of``: another project generator
    (default :func:`target_files`; the gen3 driver passes its own). Generation errors are
    :class:`UsageError` with their messages; a failed build a :class:`~exsce.bdd.run.cache.TargetBuildError`."""
    robot = world_robot(Path(setup.world_file))
    choice = controller_choice(setup, controller_key, robot.q0)
    cache_dir = Path(setup.cache_dir)
    ikey = inputs_key(setup, target, choice, robot) if files_of is None else None
    if ikey is not None:
        hit = _indexed(cache_dir, target, ikey)
        if hit is not None:
            return hit, hit.path / "build" / "main"
    try:
        files = (files_of or target_files)(setup, target, choice, robot)
    except UsageError as exc:  # name the build on every line of the generator's message (the world, the options)
        where = f"the {target} build ({Path(setup.world_file).name}, controllers.{controller_key}: {choice.name})"
        raise UsageError("\n".join(f"{where}: {line}" for line in str(exc).splitlines())) from None
    info = cached_build(cache_dir, target, files)
    if ikey is not None:
        _index(cache_dir, target, ikey, info.key)
    main = info.path / "build" / "main"
    if not main.is_file():
        raise UsageError(f"{info.path}: the build has no build/main")
    return info, main
