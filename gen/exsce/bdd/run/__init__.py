"""Executable scenarios: run the Gherkin scenarios of acceptance criteria against generated controllers.

See ``docs/scenarios.md``. Jobs (:mod:`.jobs`) are executed by :mod:`.executor` (a local process
pool or Ray); each job runs behave on one scenario with a :class:`~exsce.bdd.run.world.ScenarioWorld`
attached, whose target driver (:mod:`.drivers`) builds (cached, :mod:`.cache`) and runs the target.
"""
