"""The extension API: add operators, steps, controllers and robot-interface code without editing exsce.

A plugin is a Python file with a function ``register(api)``; load it with
``exsce-gen --target sim --plugin path/to/plugin.py …`` (repeatable) or
:func:`load_plugin`. ``api`` is a :class:`PluginAPI`:

* ``api.operator(name, reads, writes, doc, lower=fn)`` — a new operator: the names of the
  arguments it reads and writes (synthesis prunes on them; an operator that writes
  nothing is a *sink* and is always kept) and its **lowering** ``fn(lowerer, op)``, which
  evaluates it on symbolic scalars (``lowerer.get(block)`` → value, ``lowerer.set(block,
  value)``, ``lowerer.g`` the :class:`~exsce.codegen.expr.ExprGraph` with ``add``, ``sub``,
  ``mul``, ``div``, ``neg``, ``const``, ``sin``, ``cos``; values are handles (scalars),
  :class:`~exsce.codegen.lower.Spatial` (twists, wrenches) or
  :class:`~exsce.codegen.lower.SymPose`). The emitter turns the result into straight-line C,
  so a new operator never needs hand-written C.
* ``api.step(step, sweep=-1, controllers=None, before="joint-force-output")`` — add a
  :class:`~exsce.synth.Step` to a sweep (index; ``-1``: the last, the inward sweep of the
  built-in controllers) of the controller solver, just before the step named ``before``
  (default: before the step that writes the ``tau`` output, so the step can change the
  blackboard slot ``tau``; appended when there is none); ``controllers``: the controller
  names it applies to (default all). A step declares what it visits (``visits``: ``"nodes"``
  and/or ``"edges"``), reads and writes blackboard slots (``ctx.board.get/put``; the slots
  of the built-in steps are listed in :mod:`exsce.synth.framework`), declares data blocks
  (``ctx.data``/``ctx.constant``) and emits operators (``ctx.op``).
* ``api.controller(name, factory, doc)`` — a new ``--controller name``: ``factory(model,
  options)`` returns a :class:`~exsce.synth.SolverSpec` with ports ``q``, ``qd`` → ``tau``
  (see :func:`exsce.synth.controllers.register_controller`; reuse
  :func:`exsce.synth.controllers.gravity_sweeps`).
* ``api.cycle_hook(fragment)`` — robot-interface / logger code: a Jinja2 template fragment of
  C statements inserted into the sim target's control loop after the controller ran and
  before the command is written. Variables: ``dof``, ``joints`` (names), ``prefix``; in C,
  ``sim.meas_q``, ``sim.meas_qd`` (measurements), ``tau`` (the command, may be changed),
  ``k`` (cycle), ``step`` (s), ``DOF``. Use only the C standard library (stdio, math).

Every mistake (a file that does not load, no ``register``, a template that does not
parse, an operator without a lowering, a step that reads data nobody wrote, an unknown
operator) is an :class:`~exsce.errors.ExsceError` at generation time (exit status 2 on the
command line), never a C compile error.
"""

from __future__ import annotations

import hashlib
import importlib.util
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import jinja2

from exsce.codegen.lower import LOWERINGS, register_lowering
from exsce.errors import ExsceError
from exsce.synth.controllers import ControllerFactory, register_controller
from exsce.synth.framework import SolverSpec, Step
from exsce.synth.operators import OPERATORS, register_operator


class PluginError(ExsceError):
    """A plugin is broken (reported at generation time)."""


@dataclass
class _StepInsertion:
    step: Step
    sweep: int
    controllers: tuple[str, ...] | None
    before: str | None


@dataclass
class PluginSet:
    """What the loaded plugins contribute to one generation (steps and cycle hooks)."""

    names: list[str] = field(default_factory=list)
    steps: list[_StepInsertion] = field(default_factory=list)
    hooks: list[tuple[str, jinja2.Template]] = field(default_factory=list)

    def apply(self, controller: str, spec: SolverSpec) -> SolverSpec:
        """``spec`` with the plugins' steps added (a new spec; ``spec`` is not changed)."""
        from exsce.synth.framework import Sweep

        sweeps = [Sweep(s.direction, list(s.steps)) for s in spec.sweeps]
        for ins in self.steps:
            if ins.controllers is not None and controller not in ins.controllers:
                continue
            try:
                steps = sweeps[ins.sweep].steps
            except IndexError:
                raise PluginError(
                    f"plugin step {getattr(ins.step, 'name', ins.step)!r}: the controller {controller!r} "
                    f"has {len(sweeps)} sweeps, no sweep {ins.sweep}"
                ) from None
            at = next((k for k, st in enumerate(steps) if getattr(st, "name", None) == ins.before), len(steps))
            steps.insert(at, ins.step)
        return SolverSpec(spec.solver, sweeps, dict(spec.parameters))

    def render_hooks(self, **variables: Any) -> list[str]:
        lines: list[str] = []
        for origin, template in self.hooks:
            try:
                text = template.render(**variables)
            except jinja2.TemplateError as exc:
                raise PluginError(f"{origin}: cycle hook: {exc}") from None
            lines.extend(line.rstrip() for line in text.strip("\n").splitlines())
        return lines


_hook_env = jinja2.Environment(
    undefined=jinja2.StrictUndefined, autoescape=False, keep_trailing_newline=False, trim_blocks=True
)


class PluginAPI:
    """What ``register(api)`` receives (see the module documentation)."""

    def __init__(self, plugins: PluginSet, origin: str) -> None:
        self._plugins = plugins
        self.origin = origin

    def operator(
        self,
        name: str,
        reads: Sequence[str],
        writes: Sequence[str],
        doc: str = "",
        *,
        lower: Callable[..., None] | None = None,
    ) -> None:
        if not callable(lower):
            raise PluginError(f"{self.origin}: operator {name!r} needs a lowering (lower=fn(lowerer, op))")
        try:
            register_operator(name, tuple(reads), tuple(writes), doc)
        except ValueError as exc:
            raise PluginError(f"{self.origin}: {exc}") from None
        register_lowering(name)(lower)

    def step(
        self,
        step: Step,
        sweep: int = -1,
        controllers: Sequence[str] | None = None,
        before: str | None = "joint-force-output",
    ) -> None:
        if not hasattr(step, "node") and not hasattr(step, "edge"):
            raise PluginError(f"{self.origin}: {step!r} is not a step (it has neither node() nor edge())")
        chosen = None if controllers is None else tuple(controllers)
        self._plugins.steps.append(_StepInsertion(step, sweep, chosen, before))

    def controller(self, name: str, factory: ControllerFactory, doc: str = "") -> None:
        register_controller(name, factory, doc)

    def cycle_hook(self, fragment: str) -> None:
        try:
            template = _hook_env.from_string(fragment)
        except jinja2.TemplateSyntaxError as exc:
            raise PluginError(f"{self.origin}: cycle hook template, line {exc.lineno}: {exc.message}") from None
        self._plugins.hooks.append((self.origin, template))

    @staticmethod
    def known_operators() -> list[str]:
        return sorted(OPERATORS)


def load_plugin(path: Path | str, plugins: PluginSet | None = None) -> PluginSet:
    """Import the plugin file ``path`` and call its ``register(api)``."""
    plugins = plugins if plugins is not None else PluginSet()
    path = Path(path)
    if not path.is_file():
        raise PluginError(f"plugin {path}: no such file")
    digest = hashlib.sha256(str(path.resolve()).encode()).hexdigest()[:12]
    spec = importlib.util.spec_from_file_location(f"exsce_plugin_{digest}", path)
    if spec is None or spec.loader is None:
        raise PluginError(f"plugin {path}: cannot be imported")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    try:
        spec.loader.exec_module(module)
    except ExsceError:
        raise
    except Exception as exc:  # the user's code: report, do not crash
        raise PluginError(f"plugin {path}: {type(exc).__name__}: {exc}") from None
    register = getattr(module, "register", None)
    if not callable(register):
        raise PluginError(f"plugin {path}: defines no register(api) function")
    try:
        register(PluginAPI(plugins, str(path)))
    except ExsceError:
        raise
    except Exception as exc:
        raise PluginError(f"plugin {path}: register(api) failed: {type(exc).__name__}: {exc}") from None
    plugins.names.append(str(path))
    return plugins


def load_plugins(paths: Sequence[Path | str]) -> PluginSet:
    plugins = PluginSet()
    for p in paths:
        load_plugin(p, plugins)
    return plugins


__all__ = ["LOWERINGS", "PluginAPI", "PluginError", "PluginSet", "load_plugin", "load_plugins"]
