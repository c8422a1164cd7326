"""``exsce-bdd``: validate acceptance criteria, generate Gherkin + steps, export the graph, list the registry.

Every user mistake ends with one line per problem on standard error and exit status 2,
never a traceback, and nothing half-written.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

from exsce.cli_support import run_command
from exsce.env.robot_options import add_robot_arguments


def _warn(loaded: object) -> None:
    for w in getattr(loaded, "warnings", []):
        print(f"exsce-bdd: {w.render()}", file=sys.stderr)


def cmd_validate(args: argparse.Namespace) -> int:
    from exsce.bdd.api import load_criteria
    from exsce.bdd.gherkin import Names, scenario_count

    loaded = load_criteria(args.models, args.plugin or [], max_scenarios=args.max_scenarios)
    _warn(loaded)
    names = Names(dict(loaded.criteria.prefixes))
    for s in loaded.criteria.stories:
        print(f"{names.curie(str(s.node))}: ok: {len(s.variants)} variants, {scenario_count(s)} scenarios")
    return 0


def cmd_gherkin(args: argparse.Namespace) -> int:
    from exsce.bdd.api import feature_tree, load_criteria
    from exsce.output import write_tree

    loaded = load_criteria(args.models, args.plugin or [], max_scenarios=args.max_scenarios)
    _warn(loaded)
    for p in write_tree(Path(args.output), feature_tree(loaded, outline=args.outline)):
        print(p)
    return 0


def cmd_export(args: argparse.Namespace) -> int:
    from exsce.bdd.api import load_graph
    from exsce.bdd.export import export_text
    from exsce.output import write_file

    graph = load_graph(args.models)
    text = export_text(graph, args.format)
    if args.output is None:
        sys.stdout.write(text)
    else:
        print(write_file(Path(args.output), text))
    return 0


def cmd_list(args: argparse.Namespace) -> int:
    from exsce.bdd.registry import registry_with
    from exsce.bdd.steps import step_patterns

    reg = registry_with(args.plugin or [])
    if args.steps:
        for p in step_patterns(reg):
            print(f"{p.hook:18s} {p.pattern}")
        return 0
    for e in reg.entries.values():
        types = ", ".join(str(t) for t in e.types) or "-"
        print(f"{e.kind:10s} {e.key:16s} {e.template or '(from the model)'}")
        print(f"{'':10s} {'':16s} types: {types}; hook: {e.hook}")
    return 0


def cmd_run(args: argparse.Namespace) -> int:
    from exsce.bdd.run.cli_run import run_sweep

    return run_sweep(args)


def cmd_search(args: argparse.Namespace) -> int:
    from exsce.bdd.search.run import run_search

    return run_search(args)


def cmd_report(args: argparse.Namespace) -> int:
    from exsce.bdd.run.report import load_results, merge_reports, write_reports
    from exsce.errors import UsageError

    dirs: list[Path] = list(args.report_dir)
    if args.output is None:
        if len(dirs) > 1:
            raise UsageError("several report folders: merge them with -o OUT (a new folder)")
        for p in write_reports(dirs[0], load_results(dirs[0])):
            print(p)
        return 0
    from exsce.output import check_folder

    check_folder(args.output)
    results, conflicts = merge_reports(dirs, args.output)
    for line in conflicts:
        print(f"exsce-bdd report: conflict: {line}", file=sys.stderr)
    print(f"{args.output}: {len(results)} jobs from {len(dirs)} report folders, {len(conflicts)} conflicts")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="exsce-bdd", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command")

    def models(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "models",
            nargs="+",
            type=Path,
            help="BDD model files: JSON-LD (.json) or text syntax (.bdd, with its imports); a folder = its files",
        )

    def max_scenarios(p: argparse.ArgumentParser) -> None:
        from exsce.bdd.model import MAX_SCENARIOS

        p.add_argument(
            "--max-scenarios",
            type=int,
            default=MAX_SCENARIOS,
            metavar="N",
            help="refuse a variation of more than N scenarios or a selection of more than N sets"
            f" (default {MAX_SCENARIOS})",
        )

    def plugin(p: argparse.ArgumentParser) -> None:
        p.add_argument(
            "--plugin",
            action="append",
            type=Path,
            metavar="FILE",
            help="Python file with register(api) adding predicates/behaviours (repeatable)",
        )

    p = sub.add_parser("validate", help="check models (SHACL + semantic checks); exit 0 when valid, 2 when not")
    models(p)
    plugin(p)
    max_scenarios(p)
    p.set_defaults(func=cmd_validate)
    p = sub.add_parser("gherkin", help="write one .feature per user story and steps/exsce_steps.py")
    models(p)
    plugin(p)
    max_scenarios(p)
    p.add_argument("-o", "--output", required=True, type=Path, help="output folder")
    p.add_argument(
        "--outline",
        action="store_true",
        help="one Scenario Outline + Examples per variant instead of one Scenario per variation row",
    )
    p.set_defaults(func=cmd_gherkin)
    p = sub.add_parser("export", help="write the models' graph as JSON-LD or Turtle")
    models(p)
    p.add_argument("--format", choices=("jsonld", "ttl"), default="jsonld")
    p.add_argument("-o", "--output", type=Path, help="output file (default: standard output)")
    p.set_defaults(func=cmd_export)
    p = sub.add_parser("list", help="list the registry's predicates and behaviours (or --steps: the step patterns)")
    plugin(p)
    p.add_argument("--steps", action="store_true", help="list the step patterns instead")
    p.set_defaults(func=cmd_list)

    def sweep_options(p: argparse.ArgumentParser, default_out: str) -> None:
        """The options ``run`` and ``search`` share: inputs, targets, binding, the executor, the jobs' limits."""
        p.add_argument(
            "inputs",
            nargs="+",
            type=Path,
            help=".feature files or folders (with their steps/), or BDD models (.bdd, .json, a folder of them)",
        )
        p.add_argument(
            "--target",
            action="append",
            required=True,
            metavar="T",
            help="sim, mujoco or kinova_gen3 (repeatable, or a comma-separated list)",
        )
        p.add_argument(
            "--binding", type=Path, metavar="FILE", help="binding file (default: the one *.run.json next to the inputs)"
        )
        p.add_argument("-j", "--jobs", type=int, default=0, metavar="N", help="parallel jobs (default: every core)")
        p.add_argument(
            "-o",
            "--output",
            type=Path,
            default=Path(default_out),
            metavar="REPORT_DIR",
            help=f"report folder (default: {default_out})",
        )
        p.add_argument(
            "--resume", action="store_true", help="skip the jobs that already have a result in REPORT_DIR/jobs"
        )
        p.add_argument(
            "--executor", choices=("local", "ray"), default="local", help="local process pool (default) or Ray"
        )
        p.add_argument(
            "--workers",
            metavar="MODE",
            help="fork: jobs forked by a warm fork server (default on Linux; Ray: actors holding one); "
            "process: a fresh interpreter per job (the reference)",
        )
        p.add_argument("--address", metavar="ADDR", help="Ray cluster address (default: start a local Ray instance)")
        p.add_argument(
            "--timeout", type=float, default=600.0, metavar="S", help="wall-clock limit per job (default 600 s)"
        )
        p.add_argument(
            "-n",
            "--name",
            action="append",
            metavar="REGEX",
            help="only the scenarios whose name matches (repeatable; Python regular expression, searched)",
        )
        p.add_argument(
            "--cache-dir",
            type=Path,
            metavar="DIR",
            help="build cache (default: $EXSCE_CACHE_DIR, $XDG_CACHE_HOME/exsce/run, else ~/.cache/exsce/run)",
        )
        p.add_argument("-q", "--quiet", action="store_true", help="no line per finished job")
        plugin(p)
        max_scenarios(p)

    p = sub.add_parser(
        "run",
        help="execute every scenario on targets (sim, mujoco, kinova_gen3); write junit.xml, summary.json, index.html",
        description="Run scenarios × targets × worlds in parallel; exit 0 when all pass, 1 when any does not, "
        "2 on bad input, 130 when interrupted (docs/scenarios-runner.md).",
    )
    sweep_options(p, "exsce-report")
    p.add_argument(
        "--world",
        action="append",
        type=Path,
        default=[],
        metavar="W",
        help="world file replacing the binding's (repeatable: one job per world)",
    )
    p.add_argument(
        "--no-variants", action="store_true", help="leave out the binding's floor-plan variants (its world, or --world)"
    )
    add_robot_arguments(p)
    p.set_defaults(func=cmd_run)
    p = sub.add_parser(
        "search",
        help="search the space of a scenario's binding, world and floor plan for the points where it fails",
        description="Evaluate one scenario at points an optimiser chooses to minimise its robustness margin; write "
        "search.json, the failures as rerunnable bindings, plots; exit 0 when no failure was found, 1 when one "
        "was, 2 on bad input, 130 when interrupted (docs/search.md).",
    )
    sweep_options(p, "exsce-search")
    from exsce.bdd.search.optimiser import METHODS

    p.add_argument(
        "--param",
        action="append",
        metavar="PLACE=DIST",
        help="a searched parameter, e.g. '/objects/k:cup/position/0=uniform(-0.6, -0.3)', "
        "'world:/robot/pose/xyz/1=normal(0, 0.02)', 'variation:kitchen.shape.width' (repeatable; adds to and "
        'overrides the binding\'s "search" object)',
    )
    p.add_argument("--method", default="tpe", help=f"{', '.join(METHODS)} (default tpe)")
    p.add_argument("--budget", type=int, default=60, metavar="N", help="evaluations at most (default 60)")
    p.add_argument("--time-budget", type=float, metavar="S", help="start no new round after S seconds")
    p.add_argument("--seed", type=int, default=0, help="the optimiser's seed (default 0)")
    p.add_argument("--batch", type=int, metavar="N", help="points per round, evaluated in parallel (default 4)")
    p.add_argument("--keep", type=int, default=5, metavar="N", help="closest passes written out (default 5)")
    p.set_defaults(func=cmd_search)
    p = sub.add_parser(
        "report",
        help="render the reports again from REPORT_DIR/jobs; with -o OUT, merge report folders (shards) into OUT",
    )
    p.add_argument("report_dir", type=Path, nargs="+", metavar="REPORT_DIR")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        metavar="OUT",
        help="merge the REPORT_DIRs into this new folder (a job key in several: the first folder's result)",
    )
    p.set_defaults(func=cmd_report)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of ``exsce-bdd``; returns the exit status."""
    return run_command("exsce-bdd", build_parser(), argv)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
