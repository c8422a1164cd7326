"""Namespaces of the two BDD metamodel generations and of the exsce extension."""

from __future__ import annotations

from rdflib import Namespace

#: 2024+ (secorolab) metamodel.
BDD = Namespace("https://secorolab.github.io/metamodels/acceptance-criteria/bdd#")
TIME = Namespace("https://secorolab.github.io/metamodels/time#")
BHV = Namespace("https://secorolab.github.io/metamodels/behaviour#")
TASK = Namespace("https://secorolab.github.io/metamodels/task#")
AGN = Namespace("https://secorolab.github.io/metamodels/agent#")
ENV = Namespace("https://secorolab.github.io/metamodels/environment#")

#: 2023 (hbrs-sesame) metamodel.
BDD23 = Namespace("https://hbrs-sesame.github.io/metamodels/acceptance-criteria/bdd#")
TASK23 = Namespace("https://hbrs-sesame.github.io/metamodels/task#")
EVT23 = Namespace("https://hbrs-sesame.github.io/metamodels/coordination/event#")
BHV23 = Namespace("https://hbrs-sesame.github.io/metamodels/behaviour#")

#: exsce's own additions (user-story narrative).
XBDD = Namespace("https://w3id.org/exsce/metamodels/bdd-extension#")

#: Context URLs of the current metamodel, in the order exported documents list them.
CONTEXT_BASE = "https://secorolab.github.io/metamodels/acceptance-criteria/bdd/"
EXPORT_CONTEXTS: tuple[str, ...] = (
    *(
        CONTEXT_BASE + n
        for n in ("bdd.json", "behaviour.json", "task.json", "time.json", "agent.json", "environment.json")
    ),
    "https://w3id.org/exsce/metamodels/bdd-extension.json",
)

#: Prefixes used to print IRIs of the metamodels.
PREFIXES: dict[str, str] = {
    "bdd": str(BDD),
    "time": str(TIME),
    "bhv": str(BHV),
    "task": str(TASK),
    "agn": str(AGN),
    "env": str(ENV),
    "bdd23": str(BDD23),
    "task23": str(TASK23),
    "evt23": str(EVT23),
    "xbdd": str(XBDD),
}
