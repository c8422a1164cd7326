"""The Jinja2 environment of every C template: the shared solver/library ones
(``exsce/codegen/templates/``) and each target's own, named ``<target>/<file>.j2``
(``targets/<target>/`` in the checkout, package ``exsce.targets``)."""

from __future__ import annotations

import jinja2

from exsce.codegen.emit import portable_prototype

env = jinja2.Environment(
    loader=jinja2.ChoiceLoader(
        [jinja2.PackageLoader("exsce.codegen", "templates"), jinja2.PackageLoader("exsce.targets", ".")]
    ),
    trim_blocks=True,
    lstrip_blocks=True,
    keep_trailing_newline=True,
    undefined=jinja2.StrictUndefined,
    autoescape=False,
)
env.filters["portable_prototype"] = portable_prototype
