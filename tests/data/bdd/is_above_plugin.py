"""Test plugin: adds an 'is above' predicate to the exsce-bdd registry."""


def register(api):
    bdd = "https://secorolab.github.io/metamodels/acceptance-criteria/bdd#"
    api.predicate(
        "is-above",
        "https://w3id.org/exsce/examples/bdd#IsAbovePredicate",
        '"{obj}" is above "{ws}"',
        [("obj", bdd + "ref-object", "object"), ("ws", bdd + "ref-workspace", "workspace")],
        hook="is_above",
    )
