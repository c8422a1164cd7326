"""The synthesized algorithm as JSON-LD (comp-rob2b algorithm vocabulary).

The graph has one ``algo:Algorithm`` node with its data blocks (``algo:data``), its
operators (``algo:function``) and an ``algo:Schedule`` whose ``algo:trigger-chain`` is
the ordered list of operators. Data blocks and operators are typed with exsce terms
(``exsce-algo:Pose``, ``exsce-op:compose-pose``, …) and keep the IRIs of the model
elements they represent (``exsce-algo:represents``). The context is embedded, so the
document needs no network to be read.
"""

from __future__ import annotations

from typing import Any

from exsce.ir import IR_VERSION, Algorithm
from exsce.json_text import dumps_indent1

ALGO = "https://comp-rob2b.github.io/metamodels/algorithm#"
EXSCE_ALGO = "https://exsce.github.io/metamodels/algorithm#"
EXSCE_OP = "https://exsce.github.io/metamodels/operator#"


def _camel(quantity: str) -> str:
    return "".join(part.capitalize() for part in quantity.split("-"))


def algorithm_to_jsonld(algorithm: Algorithm, base: str | None = None) -> dict[str, Any]:
    """A JSON-LD document (dict) describing ``algorithm``; deterministic."""
    base = base or f"https://exsce.github.io/generated/{algorithm.model}/{algorithm.name}/"
    context: dict[str, Any] = {
        "@base": base,
        "algo": ALGO,
        "exsce-algo": EXSCE_ALGO,
        "exsce-op": EXSCE_OP,
        "Algorithm": "algo:Algorithm",
        "Schedule": "algo:Schedule",
        "trigger-chain": {"@id": "algo:trigger-chain", "@type": "@id", "@container": "@list"},
        "data": {"@id": "algo:data", "@type": "@id"},
        "function": {"@id": "algo:function", "@type": "@id"},
        "schedule": {"@id": "algo:schedule", "@type": "@id"},
        "represents": {"@id": "exsce-algo:represents", "@type": "@id"},
        "role": "exsce-algo:role",
        "about": "exsce-algo:about",
        "comment": "exsce-algo:comment",
        "ir-version": "exsce-algo:ir-version",
        "solver": "exsce-algo:solver",
        "value": {"@id": "exsce-algo:value", "@type": "@json"},
        "port": {"@id": "exsce-algo:port", "@type": "@json"},
        "params": {"@id": "exsce-op:params", "@type": "@json"},
    }
    graph: list[dict[str, Any]] = []
    schedule_id = f"{algorithm.name}-schedule"
    graph.append(
        {
            "@id": algorithm.name,
            "@type": "Algorithm",
            "ir-version": IR_VERSION,
            "solver": algorithm.solver,
            "data": sorted(algorithm.data),
            "function": list(algorithm.schedule),
            "schedule": schedule_id,
        }
    )
    graph.append({"@id": schedule_id, "@type": "Schedule", "trigger-chain": list(algorithm.schedule)})
    for name, block in algorithm.data.items():
        node: dict[str, Any] = {"@id": name, "@type": f"exsce-algo:{_camel(block.quantity)}", "role": block.role}
        if block.about:
            node["about"] = block.about
        if block.represents:
            node["represents"] = block.represents
        if block.value is not None:
            node["value"] = block.value
        if block.port is not None:
            node["port"] = block.port
        graph.append(node)
    for name in algorithm.schedule:
        op = algorithm.operators[name]
        node = {"@id": name, "@type": f"exsce-op:{op.operator}"}
        for role, target in op.args.items():
            node[f"exsce-op:{role}"] = {"@id": target}
        if op.params:
            node["params"] = op.params
        if op.comment:
            node["comment"] = op.comment
        graph.append(node)
    return {"@context": context, "@graph": graph}


def algorithm_jsonld_text(algorithm: Algorithm) -> str:
    """The text of ``algorithm``'s JSON-LD file: ``json.dumps(algorithm_to_jsonld(algorithm), indent=1)``
    and a newline (written by :func:`exsce.json_text.dumps_indent1`, the same bytes, faster)."""
    return dumps_indent1(algorithm_to_jsonld(algorithm)) + "\n"
