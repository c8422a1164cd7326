"""exsce-bdd timings: the largest reference story (sorting, 70 scenarios) and a synthetic 10 000-row story
(100 objects × 10 workspaces × 10 agents in a table).

Run: python benchmarks/bdd_bench.py  (needs ../shared/reference/bdd for the reference story)

Each figure is load + SHACL + semantic checks + Gherkin + step library (what ``exsce-bdd gherkin``
does before writing), wall clock and CPU time of this process, median of 3 runs.
"""

from __future__ import annotations

import json
import os
import statistics
import tempfile
import time
from pathlib import Path

from exsce.bdd.api import feature_tree, load_criteria

REPO = Path(__file__).resolve().parents[1]
SECO = REPO.parent / "shared/reference/bdd/models-secorolab-bdd"
KITCHEN = REPO / "tests/data/bdd/kitchen"


def _time(files: list[Path]) -> tuple[float, float, int]:
    walls, cpus, n = [], [], 0
    for _ in range(3):
        t0, c0 = time.perf_counter(), time.process_time()
        tree = feature_tree(load_criteria(files))
        walls.append(time.perf_counter() - t0)
        cpus.append(time.process_time() - c0)
        n = sum(t.count("\n  Scenario: ") for t in tree.values())
    return statistics.median(walls), statistics.median(cpus), n


def synthetic(folder: Path, side: int = 10) -> list[Path]:
    """The kitchen story with a table of ``side**2 * side`` rows: ``side**2`` objects × ``side`` workspaces ×
    ``side`` agents, all of them in the scene (the scene Givens repeat in every scenario, as in the reference)."""
    template = folder / "template.json"
    template.write_text((KITCHEN / "template.json").read_text())
    doc = json.loads((KITCHEN / "variant.json").read_text())
    objects = [f"k:obj-{k}" for k in range(side * side)]
    workspaces = [f"k:ws-{k}" for k in range(side)]
    agents = [f"k:arm-{k}" for k in range(side)]
    for node in doc["@graph"]:
        if node["@id"] == "k:scene-objects":
            node["has-object"] = objects
        if node["@id"] == "k:scene-workspaces":
            node["has-workspace"] = workspaces
        if node["@id"] == "k:scene-agents":
            node["has-agent"] = agents
        if node["@id"] == "k:product":
            node["@type"] = ["bdd:TaskVariation", "bdd:TableVariation"]
            node.pop("of-sets")
            node["rows"] = [[o, w, a] for o in objects for w in workspaces for a in agents]
    variant = folder / "variant.json"
    variant.write_text(json.dumps(doc))
    return [template, variant]


def main() -> None:
    print(f"{os.cpu_count()} cores, load average {os.getloadavg()[0]:.2f}")
    if SECO.exists():
        with tempfile.TemporaryDirectory() as tmp:
            src = json.loads((SECO / "templates/sorting.tmpl.json").read_text())
            for node in src["@graph"]:
                if node.get("variable") == "var-forall-obj":
                    node["variable"] = "tmpl:var-forall-obj"  # the reference's one relative IRI
            fixed = Path(tmp) / "sorting.tmpl.json"
            fixed.write_text(json.dumps(src))
            files = [
                fixed,
                SECO / "variations/sorting-secorolab-isaac.var.json",
                SECO / "scenes",
                SECO / "environments",
                SECO / "agents",
            ]
            wall, cpu, n = _time(files)
            print(f"reference sorting story: {n} scenarios, {wall:.2f} s wall, {cpu:.2f} s CPU (aim < 2 s)")
    with tempfile.TemporaryDirectory() as tmp:
        wall, cpu, n = _time(synthetic(Path(tmp), 10))
        print(f"synthetic story: {n} scenarios, {wall:.2f} s wall, {cpu:.2f} s CPU (aim < 10 s)")


if __name__ == "__main__":
    main()
