"""Small rotation helpers shared by the URDF reader and writer and the validators."""

from __future__ import annotations

import math
import re

import numpy as np

#: Tolerance on |RᵀR − I| entries and on |det R − 1| for a rotation to be accepted.
ROTATION_TOLERANCE = 1e-6


def rpy_to_matrix(roll: float, pitch: float, yaw: float) -> np.ndarray:
    """URDF convention: R = Rz(yaw) · Ry(pitch) · Rx(roll) (fixed axes x, y, z)."""
    cr, sr = _cos_sin(roll)
    cp, sp = _cos_sin(pitch)
    cy, sy = _cos_sin(yaw)
    return np.array(
        [
            [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
            [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
            [-sp, cp * sr, cp * cr],
        ]
    )


def _cos_sin(angle: float) -> tuple[float, float]:
    """cos and sin, exact at multiples of π/2 (so that snapped angles give exact 0 and ±1)."""
    quarter = angle / (math.pi / 2)
    k = round(quarter)
    if abs(quarter - k) < 1e-15 * max(1.0, abs(quarter)) or (k != 0 and angle == k * (math.pi / 2)):
        return ((1.0, 0.0), (0.0, 1.0), (-1.0, 0.0), (0.0, -1.0))[k % 4]
    return math.cos(angle), math.sin(angle)


def matrix_to_rpy(r: np.ndarray) -> tuple[float, float, float]:
    """Inverse of :func:`rpy_to_matrix` (pitch in [−π/2, π/2])."""
    pitch = math.atan2(-r[2, 0], math.hypot(r[0, 0], r[1, 0]))
    if abs(abs(pitch) - math.pi / 2) < 1e-12:
        yaw = 0.0
        roll = math.atan2(math.copysign(1.0, pitch) * r[0, 1], r[1, 1])
    else:
        roll = math.atan2(r[2, 1], r[2, 2])
        yaw = math.atan2(r[1, 0], r[0, 0])
    return roll, pitch, yaw


def snap_angle(angle: float, tolerance: float) -> float:
    """``angle`` replaced by the nearest multiple of π/2 when within ``tolerance`` of it."""
    k = round(angle / (math.pi / 2))
    exact = k * (math.pi / 2)
    return exact if abs(angle - exact) <= tolerance else angle


def rotation_defect(r: np.ndarray) -> tuple[float, float]:
    """(max |RᵀR − I| entry, det R): how far ``r`` is from a proper rotation."""
    return float(np.max(np.abs(r.T @ r - np.eye(3)))), float(np.linalg.det(r))


def axis_rotation(axis: np.ndarray, angle: float) -> np.ndarray:
    """Rotation by ``angle`` about the unit vector ``axis`` (Rodrigues)."""
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    t = 1.0 - c
    return np.array(
        [
            [c + x * x * t, x * y * t - z * s, x * z * t + y * s],
            [y * x * t + z * s, c + y * y * t, y * z * t - x * s],
            [z * x * t - y * s, z * y * t + x * s, c + z * z * t],
        ]
    )


def inertia_problem(mass: float, tensor: np.ndarray) -> tuple[str, bool] | None:
    """Why ``(mass, tensor about the COM)`` is not physical, or ``None`` when it is.

    Accepted: mass > 0 with a symmetric rotational inertia whose principal moments are
    non-negative and satisfy the triangle inequality (each ≤ the sum of the other two),
    within 1e-9 of the trace; or mass 0 with a zero tensor (a massless body).
    Returns ``(message, usable)``: ``usable`` is true when the numbers can still be
    computed with (only the principal moments are non-physical, as in some public URDFs).
    """
    if mass < 0:
        return f"the mass is negative ({mass:g} kg)", False
    if mass == 0.0:
        return None if not np.any(tensor) else ("a body of mass 0 cannot have a rotational inertia", False)
    if not np.allclose(tensor, tensor.T, rtol=0, atol=1e-12):
        return "the rotational inertia is not symmetric", False
    moments = np.linalg.eigvalsh(tensor)
    tol = 1e-9 * max(float(np.trace(tensor)), 1e-12)
    if moments[0] < -tol:
        return f"the rotational inertia is not positive semi-definite (principal moment {moments[0]:.6g} kg·m²)", True
    if moments[2] > moments[0] + moments[1] + tol:
        return (
            f"the principal moments {moments[0]:.6g}, {moments[1]:.6g}, {moments[2]:.6g} kg·m² violate the "
            "triangle inequality: no rigid body has this inertia",
            True,
        )
    return None


_IDENT_BAD = re.compile(r"[^0-9A-Za-z_]+")


def c_identifier(name: str) -> str:
    """``name`` made a valid C identifier: other characters become '_', no leading digit."""
    ident = _IDENT_BAD.sub("_", name).strip("_") or "unnamed"
    if ident[0].isdigit():
        ident = "n" + ident
    return ident


def natural_key(name: str) -> tuple[object, ...]:
    """Sort key that orders 'joint2' before 'joint10'."""
    return tuple(int(part) if part.isdigit() else part for part in re.split(r"(\d+)", name))
