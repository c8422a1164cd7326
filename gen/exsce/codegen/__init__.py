"""The code generation stage: algorithms → straight-line C99 (Jinja2 templates).

Public API:

* :func:`generate_project` ``(model, solver="rne", target="print", out_dir, *, gravity,
  end_frame, prefix, solvers, trig, controller, controller_options, sim, plugins, precision) ->
  list[Path]`` — a self-contained CMake project (targets ``print`` and ``sim``);
* :func:`load_plugins` — the extension API (:mod:`exsce.codegen.plugins`);
* :func:`generate_sources` — header + sources of several solvers, in memory;
* :func:`generate_function` — one :class:`~exsce.ir.Algorithm` (e.g. read back from
  its IR) as C;
* :func:`lower` / :func:`emit_body` — the symbolic lowering and the emitter.
"""

from exsce.codegen import lower_dynamics as _lower_dynamics  # noqa: F401  (registers lowerings)
from exsce.codegen.emit import emit_body, signature
from exsce.codegen.lower import lower, register_lowering
from exsce.codegen.plugins import PluginAPI, PluginError, PluginSet, load_plugin, load_plugins
from exsce.codegen.project import (
    TARGETS,
    CFunction,
    GeneratedSources,
    SimOptions,
    generate_function,
    generate_project,
    generate_sources,
    header_name,
    model_prefix,
)

__all__ = [
    "TARGETS",
    "CFunction",
    "GeneratedSources",
    "PluginAPI",
    "PluginError",
    "PluginSet",
    "SimOptions",
    "emit_body",
    "generate_function",
    "generate_project",
    "generate_sources",
    "header_name",
    "load_plugin",
    "load_plugins",
    "lower",
    "model_prefix",
    "register_lowering",
    "signature",
]
