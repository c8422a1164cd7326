"""``exsce-bdd search``: falsification of a scenario over a space of bindings, worlds and floor plans.

:mod:`space` (parameters and distributions), :mod:`points` (a point's files), :mod:`optimiser` (the samplers),
:mod:`run` (the loop over rounds of parallel evaluations), :mod:`output` (search.json, the rerunnable failures,
the plots). ``docs/search.md`` is the user's guide.
"""
