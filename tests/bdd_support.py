"""Shared helpers of the exsce-bdd tests: reference model sets, running the CLI, behave dry runs."""

from __future__ import annotations

import ast
import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
from rdflib import XSD, Graph, Literal

from exsce.bdd.run.recording import Recording, RunPlan

from conftest import reference

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "bdd"


def ref(*parts: str) -> Path:
    """A path of the research material's ``bdd`` folder; skips the test when it is absent (conftest)."""
    return reference("bdd", *parts)


def seco(*parts: str) -> Path:
    """A path of the secorolab bdd models in the research material (skips when absent)."""
    return ref("models-secorolab-bdd", *parts)


def seco_support() -> list[Path]:
    """The scenes, environments and agents the secorolab templates need."""
    return [seco("scenes"), seco("environments"), seco("agents")]


def pickplace_files() -> list[Path]:
    return [
        seco("templates", "pickplace.tmpl.json"),
        seco("variations", "pickplace-secorolab-isaac.var.json"),
        *seco_support(),
    ]


def sorting_fixed(tmp: Path) -> Path:
    """The reference sorting template with its one relative IRI given the prefix the others use."""
    doc = json.loads(seco("templates", "sorting.tmpl.json").read_text())
    for node in doc["@graph"]:
        if node.get("variable") == "var-forall-obj":
            node["variable"] = "tmpl:var-forall-obj"
    out = tmp / "sorting.tmpl.json"
    out.write_text(json.dumps(doc))
    return out


def run_cli(*args: object) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "exsce.bdd.cli", *map(str, args)], capture_output=True, text=True, timeout=120, cwd=ROOT
    )


def dry_run(folder: Path) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [sys.executable, "-m", "behave", "--dry-run", "--no-color", "-f", "plain", str(folder)],
        capture_output=True,
        text=True,
        timeout=120,
        cwd=folder,
    )


def step_prefixes(folder: Path) -> dict[str, str]:
    text = (folder / "steps" / "exsce_steps.py").read_text()
    m = re.search(r"^PREFIXES = (.*)$", text, re.M)
    assert m
    return ast.literal_eval(m.group(1))


def plain(g: Graph) -> Graph:
    """``"x"^^xsd:string`` as ``"x"`` (the same RDF 1.1 literal, two rdflib terms)."""
    out = Graph()
    for s, p, o in g:
        out.add((s, p, Literal(str(o)) if isinstance(o, Literal) and o.datatype == XSD.string else o))
    return out


class PlanDriver:
    """Records the run plan; every segment takes 0.1 s at the start configuration."""

    capabilities = frozenset({"hold", "move", "reach", "grip", "pick"})

    def __init__(self) -> None:
        self.plans: list[RunPlan] = []

    def run(self, plan: RunPlan, work_dir: Path) -> Recording:
        self.plans.append(plan)
        n = len(plan.segments) + 1
        events = {"run-start": 0.0, **{s.end_event: 0.1 * (k + 1) for k, s in enumerate(plan.segments)}}
        events.update({s.start_event: 0.1 * k for k, s in enumerate(plan.segments)})
        q = np.repeat(np.array([plan.q0]), n, axis=0)
        return Recording(
            np.linspace(0, 0.1 * (n - 1), n), q, 0 * q, 0 * q, tuple(f"j{i}" for i in range(q.shape[1])), events
        )

    def close(self) -> None:
        pass


#: the exsce steps of the runner's end-to-end projects (hold, holds still, at configuration, open a door)
E2E_PATTERNS = (
    ('"{agn:Value}" holds its position for "{duration:Value}"', "hold"),
    ('"{agn:Value}" holds still within "{tol:Value}"', "holds_still"),
    ('"{agn:Value}" is at configuration "{cfg:Value}"', "at_configuration"),
    ('"{agn:Value}" opens "{obj:Value}"', "open_door"),
)


def e2e_project(d: Path, feature_name: str, feature: str, user_steps: dict[str, str], name: str) -> Path:
    """A scenario project in ``d``: the feature, the exsce steps (:data:`E2E_PATTERNS`) and ``user_steps``
    (file name -> source) in ``steps/``, the two-room world of ``tests/data/world`` and a binding ``name``
    (the Gen3 ``k:gen3``, the door ``k:door``, a far configuration ``k:cfg-far``) beside them."""
    import shutil

    from exsce.bdd.steps import StepPattern, render_step_module

    (d / "steps").mkdir(parents=True)
    (d / feature_name).write_text(feature)
    patterns = [StepPattern(text, hook, "none") for text, hook in E2E_PATTERNS]
    (d / "steps" / "exsce_steps.py").write_text(render_step_module(patterns, {"k": "https://example.org/k#"}, []))
    for file, source in user_steps.items():
        (d / "steps" / file).write_text(source)
    world = Path(__file__).resolve().parent / "data" / "world"
    shutil.copy(world / "two.world.json", d)
    shutil.copy(world / "two.floorplan", d)
    binding = {
        "binding": name,
        "world": "two.world.json",
        "prefixes": {"k": "https://example.org/k#"},
        "agents": {"k:gen3": {"end_frame": None}},
        "objects": {"k:door": {"instance": "door-1"}},
        "configurations": {"k:cfg-far": [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]},
    }
    (d / f"{name}.run.json").write_text(json.dumps(binding))
    return d
