"""Target drivers: build a target project (cached) and run a :class:`~exsce.bdd.run.recording.RunPlan` on it."""
