"""The point proposers of ``exsce-bdd search``: Optuna's samplers over the unit cube, told in a fixed order.

``cmaes`` (CMA-ES, through the ``cmaes`` package), ``tpe`` (tree-structured Parzen estimators), and the baselines
``sobol`` (a scrambled Sobol sequence, scipy's) and ``random``. Every parameter is one coordinate ``u ∈ [0, 1]``
(:mod:`exsce.bdd.search.space` maps it to its distribution). Points are asked in batches (one per round of
parallel evaluations) and the margins told back in the order they were asked, so that a seed gives the same
points whatever the order the evaluations finish in, and a resumed search (its evaluations read back from the
report folder) asks exactly the points the interrupted one would have.
"""

from __future__ import annotations

import logging
import math
import warnings
from collections.abc import Sequence
from typing import Any

METHODS = ("cmaes", "tpe", "sobol", "random")


class Proposer:
    """Ask batches of unit-cube points, tell their objective (None: the point could not be evaluated)."""

    def __init__(self, method: str, dims: int, seed: int, budget: int) -> None:
        import optuna
        from optuna.distributions import BaseDistribution, FloatDistribution

        optuna.logging.set_verbosity(optuna.logging.WARNING)
        logging.getLogger("optuna").setLevel(logging.WARNING)
        self.dims = dims
        # Optuna's CMA-ES needs two dimensions at least: a one-parameter search gets a second, unused one
        searched = max(dims, 2) if method == "cmaes" else dims
        self.space: dict[str, BaseDistribution] = {f"u{k}": FloatDistribution(0.0, 1.0) for k in range(searched)}
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # experimental-feature warnings of some samplers
            self.study = optuna.create_study(direction="minimize", sampler=_sampler(method, seed, dims, budget))
        self._open: list[Any] = []

    def ask(self, n: int) -> list[list[float]]:
        """``n`` new points (each ``dims`` coordinates in [0, 1])."""
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            trials = [self.study.ask(self.space) for _ in range(n)]
        self._open += trials
        return [[float(t.params[f"u{k}"]) for k in range(self.dims)] for t in trials]

    def tell(self, objectives: Sequence[float | None]) -> None:
        """The objectives of the points asked and not told yet, in the order they were asked."""
        import optuna

        assert len(objectives) == len(self._open), "tell every point of the batch"
        for trial, value in zip(self._open, objectives, strict=True):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                if value is None:
                    self.study.tell(trial, state=optuna.trial.TrialState.FAIL)
                else:
                    self.study.tell(trial, float(value))
        self._open = []


def _sampler(method: str, seed: int, dims: int, budget: int) -> Any:
    import optuna

    if method == "cmaes":
        # a population of at least 8, restarted with a larger one when it converges (IPOP)
        pop = max(8, 4 + int(3 * math.log(max(dims, 2))))
        return optuna.samplers.CmaEsSampler(
            seed=seed,
            n_startup_trials=0,
            popsize=pop,
            sigma0=0.25,
            restart_strategy="ipop",
            warn_independent_sampling=False,
        )
    if method == "tpe":
        startup = max(4, min(10, budget // 5))
        return optuna.samplers.TPESampler(seed=seed, n_startup_trials=startup, multivariate=True)
    if method == "sobol":
        return optuna.samplers.QMCSampler(qmc_type="sobol", scramble=True, seed=seed, warn_independent_sampling=False)
    if method == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ValueError(method)
