"""Acceptance criteria: BDD models (JSON-LD or the text syntax) → validated scenarios → Gherkin and steps.

Stages: :mod:`.loader` (offline JSON-LD into rdflib, through :mod:`exsce.model.jsonld_loader`),
:mod:`.extract` (graph → :mod:`.model` objects, both metamodel generations), :mod:`.validate`
(SHACL + semantic checks), :mod:`.registry` (predicates and behaviours: Gherkin text, step
pattern, evaluation hook), :mod:`.gherkin`, :mod:`.steps` and :mod:`.language` (textX syntax).
"""
