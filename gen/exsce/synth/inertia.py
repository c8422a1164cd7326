"""Generation-time inertia helpers of the default gains (numpy, imported where used): the mass
matrix, the inertia each joint feels, deterministic sample configurations, readable rounding."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

from exsce.errors import UsageError
from exsce.model.index import RobotModel

if TYPE_CHECKING:
    import numpy as np

#: The step fraction c of the default gains: ``h·ω ≤ c`` for the fastest closed-loop mode.
PD_STEP_FRACTION = 0.2
#: The control step assumed when none is given (the 1 kHz loop of the sim and kinova_gen3 targets).
DEFAULT_STEP = 0.001


def sig(v: float, digits: int = 4) -> float:
    """``v`` rounded to ``digits`` significant digits (deterministic, readable gains)."""
    return float(f"{v:.{digits - 1}e}") + 0.0


def mass_matrix(model: RobotModel, q: Sequence[float] | np.ndarray) -> np.ndarray:
    from exsce.model.rigid_body import Dynamics  # the numpy reference dynamics (also the mock arm's)

    return Dynamics(model).mass_matrix(q)


def _primes(n: int) -> list[int]:
    out: list[int] = []
    k = 2
    while len(out) < n:
        if all(k % p for p in out):
            out.append(k)
        k += 1
    return out


def sample_configurations(model: RobotModel, center: Sequence[float], radius: float, count: int) -> np.ndarray:
    """``count`` deterministic configurations (Halton sequence) in the box ``center ± radius``,
    clipped to the joint limits."""
    import numpy as np

    joints = model.movable_joints()
    c = np.asarray(center, dtype=float)
    lows, highs = c - radius, c + radius
    for i, j in enumerate(joints):
        lo, hi = j.limits.lower, j.limits.upper
        if lo is not None and hi is not None and lo < hi:
            lows[i], highs[i] = max(lows[i], lo), min(highs[i], hi)
            if lows[i] > highs[i]:  # the center is outside the limits: keep the given value
                lows[i] = highs[i] = c[i]
    out = np.zeros((count, len(joints)))
    for d, base in enumerate(_primes(len(joints))):
        for k in range(count):
            f, r, i = 1.0, 0.0, k + 1
            while i:
                f /= base
                r += f * (i % base)
                i //= base
            out[k, d] = lows[d] + r * (highs[d] - lows[d])
    return out


def cholesky(m: np.ndarray) -> np.ndarray:
    import numpy as np

    try:
        return np.linalg.cholesky(m)
    except np.linalg.LinAlgError:
        raise UsageError(
            "pd: no default gains: the mass matrix is singular (massless bodies); give --kp and --kd"
        ) from None


def effective_inertia(m: np.ndarray) -> np.ndarray:
    """``mᵢ = 1 / (M⁻¹)ᵢᵢ``: the inertia joint i feels when the other joints are free (≤ ``Mᵢᵢ``)."""
    import numpy as np

    inv_chol = np.linalg.inv(cholesky(m))
    return 1.0 / np.einsum("ij,ij->j", inv_chol, inv_chol)
