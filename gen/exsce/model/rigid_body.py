"""Reference rigid-body dynamics of a :class:`~exsce.model.RobotModel` in numpy (the mock Gen3's
physics, the default PD gains, the singular-joint check), not the generated solvers.

Spatial vectors are ``[angular; linear]`` (Featherstone's convention), expressed in each
body's reference frame (see :mod:`exsce.model.index`). Gravity ``g`` is a vector in the
root frame (default ``(0, 0, -9.81)``); it enters as a fictitious base acceleration ``-g``.

* inverse dynamics: recursive Newton–Euler (:meth:`Dynamics.rnea`);
* mass matrix: composite-rigid-body algorithm (:meth:`Dynamics.mass_matrix`);
* forward dynamics: ``qdd = M(q)⁻¹ (tau − h(q, qd))`` (:meth:`Dynamics.forward`), with
  optional locked joints (their ``qdd`` and ``qd`` are zero, the others are solved for);
* integration: semi-implicit Euler (:meth:`Dynamics.step`).

Bodies attached by fixed joints are lumped into the moving body that carries them; bodies
welded to the root carry no dynamics.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from numpy.typing import ArrayLike

from exsce.errors import ModelError
from exsce.model.index import JointType, RobotModel


def skew(v: np.ndarray) -> np.ndarray:
    """The cross-product matrix of a 3-vector."""
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def plucker(rot: np.ndarray, pos: np.ndarray) -> np.ndarray:
    """Plücker transform from parent to child coordinates for a child pose (rot, pos) in the parent."""
    e = rot.T
    x = np.zeros((6, 6))
    x[:3, :3] = e
    x[3:, 3:] = e
    x[3:, :3] = -e @ skew(pos)
    return x


def spatial_inertia(mass: float, com: np.ndarray, rot_com: np.ndarray) -> np.ndarray:
    """6×6 inertia [angular; linear] about a frame's origin, from the mass, centre of mass and
    rotational inertia about the centre of mass (all in that frame)."""
    c = skew(com)
    i = np.zeros((6, 6))
    i[:3, :3] = rot_com + mass * c @ c.T
    i[:3, 3:] = mass * c
    i[3:, :3] = mass * c.T
    i[3:, 3:] = mass * np.eye(3)
    return i


class Dynamics:
    """Rigid-body dynamics of a model's movable joints (in :meth:`RobotModel.movable_joints` order)."""

    def __init__(self, model: RobotModel, gravity: Sequence[float] = (0.0, 0.0, -9.81)) -> None:
        self.model = model
        self.n = model.dof
        self.gravity = np.asarray(gravity, dtype=float)
        body_carrier: dict[str, tuple[int, np.ndarray]] = {model.root: (-1, np.eye(4))}
        self.parent: list[int] = []
        self.x_tree: list[np.ndarray] = []  # joint frame at q=0 w.r.t. parent carrier frame (4x4)
        self.axis: list[np.ndarray] = []
        self.prismatic: list[bool] = []
        self.s: list[np.ndarray] = []
        self.inertia: list[np.ndarray] = []
        self.names: list[str] = []
        for joint in model.joints:
            carrier, pose = body_carrier[joint.parent]
            at_zero = joint.placement.matrix().copy()
            at_zero[:3, 3] += at_zero[:3, :3] @ np.asarray(joint.offset)
            if joint.type is JointType.FIXED:
                body_carrier[joint.child] = (carrier, pose @ at_zero)
                continue
            k = len(self.parent)
            self.parent.append(carrier)
            self.x_tree.append(pose @ at_zero)
            ax = np.asarray(joint.axis, dtype=float)
            ax = ax / np.linalg.norm(ax)
            self.axis.append(ax)
            self.prismatic.append(joint.type is JointType.PRISMATIC)
            self.s.append(
                np.concatenate([np.zeros(3), ax])
                if joint.type is JointType.PRISMATIC
                else np.concatenate([ax, np.zeros(3)])
            )
            self.inertia.append(np.zeros((6, 6)))
            self.names.append(joint.name)
            body_carrier[joint.child] = (k, np.eye(4))
        for body in model.bodies:
            if body.inertia is None:
                continue
            carrier, pose = body_carrier[body.name]
            if carrier < 0:
                continue
            inertia = spatial_inertia(
                body.inertia.mass, np.asarray(body.inertia.com), np.asarray(body.inertia.rotational)
            )
            x = plucker(pose[:3, :3], pose[:3, 3])  # carrier -> body coordinates
            self.inertia[carrier] += x.T @ inertia @ x
        if self.n != len(self.parent):
            raise ModelError("dynamics: joint bookkeeping mismatch")
        self._a0 = np.concatenate([np.zeros(3), -self.gravity])
        self._prepare()

    # -- kinematics ------------------------------------------------------------------------
    def _prepare(self) -> None:
        """X(q) = P0 + sin(q)·P1 + (1 − cos(q))·P2 (revolute) or P0 + q·P1 (prismatic), stacked."""
        n = self.n
        self._p0 = np.zeros((n, 6, 6))
        self._p1 = np.zeros((n, 6, 6))
        self._p2 = np.zeros((n, 6, 6))
        self._cs = []
        for k in range(n):
            t = self.x_tree[k]
            x_tree = plucker(t[:3, :3], t[:3, 3])
            a = skew(self.axis[k])
            self._p0[k] = x_tree
            if self.prismatic[k]:
                m1 = np.zeros((6, 6))
                m1[3:, :3] = -a
                self._p1[k] = m1 @ x_tree
            else:
                k6 = np.zeros((6, 6))
                k6[:3, :3] = a
                k6[3:, 3:] = a
                self._p1[k] = -k6 @ x_tree
                self._p2[k] = k6 @ k6 @ x_tree
            self._cs.append(_crm(self.s[k]))
        self._rev = np.array([not p for p in self.prismatic])

    def _transforms(self, q: np.ndarray) -> np.ndarray:
        s = np.where(self._rev, np.sin(q), q)
        c = np.where(self._rev, 1.0 - np.cos(q), 0.0)
        return self._p0 + s[:, None, None] * self._p1 + c[:, None, None] * self._p2

    # -- dynamics --------------------------------------------------------------------------
    def rnea(self, q: ArrayLike, qd: ArrayLike, qdd: ArrayLike, gravity: bool = True) -> np.ndarray:
        """Joint forces for motion (q, qd, qdd), gravity included unless ``gravity=False``."""
        q_a = np.asarray(q, dtype=float)
        qd_a = np.asarray(qd, dtype=float)
        qdd_a = np.asarray(qdd, dtype=float)
        xs = self._transforms(q_a)
        return self._rnea(xs, qd_a, qdd_a, gravity)

    def _rnea(self, xs: np.ndarray, qd: np.ndarray, qdd: np.ndarray, gravity: bool) -> np.ndarray:
        n = self.n
        a0 = self._a0 if gravity else np.zeros(6)
        v = [np.zeros(6)] * n
        a = [np.zeros(6)] * n
        f = [np.zeros(6)] * n
        zero6 = np.zeros(6)
        for k in range(n):
            p = self.parent[k]
            sk = self.s[k]
            vp = v[p] if p >= 0 else zero6
            ap = a[p] if p >= 0 else a0
            x = xs[k]
            vk = x @ vp + sk * qd[k]
            ak = x @ ap + sk * qdd[k] - qd[k] * (self._cs[k] @ vk)
            v[k] = vk
            a[k] = ak
            ik = self.inertia[k]
            f[k] = ik @ ak + _cross_force(vk, ik @ vk)
        tau = np.zeros(n)
        for k in range(n - 1, -1, -1):
            tau[k] = self.s[k] @ f[k]
            p = self.parent[k]
            if p >= 0:
                f[p] = f[p] + xs[k].T @ f[k]
        return tau

    def gravity_torques(self, q: ArrayLike) -> np.ndarray:
        """Torques that hold the robot still at ``q``."""
        z = np.zeros(self.n)
        return self.rnea(q, z, z)

    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia matrix by the composite-rigid-body algorithm."""
        return self._crba(self._transforms(np.asarray(q, dtype=float)))

    def _crba(self, xs: np.ndarray) -> np.ndarray:
        n = self.n
        ic = [i.copy() for i in self.inertia]
        cols = [np.zeros((6, n)) for _ in range(n)]  # subtree force columns, in each body's frame
        h = np.zeros((n, n))
        for k in range(n - 1, -1, -1):
            cols[k][:, k] = ic[k] @ self.s[k]
            h[k] = self.s[k] @ cols[k]
            p = self.parent[k]
            if p >= 0:
                xt = xs[k].T
                ic[p] += xt @ ic[k] @ xs[k]
                cols[p] += xt @ cols[k]
        return np.triu(h) + np.triu(h, 1).T

    def forward(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        locked: ArrayLike | None = None,
        gravity: bool = True,
    ) -> np.ndarray:
        """Joint accelerations for torques ``tau``; ``locked`` joints get zero acceleration.

        ``gravity=False`` leaves gravity out, as if the actuators compensated it exactly.
        """
        q_a = np.asarray(q, dtype=float)
        qd_a = np.asarray(qd, dtype=float).copy()
        tau_a = np.asarray(tau, dtype=float)
        free = np.ones(self.n, dtype=bool) if locked is None else ~np.asarray(locked, dtype=bool)
        qd_a[~free] = 0.0
        xs = self._transforms(q_a)
        bias = self._rnea(xs, qd_a, np.zeros(self.n), gravity)
        qdd = np.zeros(self.n)
        if free.any():
            m = self._crba(xs)
            qdd[free] = np.linalg.solve(m[np.ix_(free, free)], (tau_a - bias)[free])
        return qdd

    def step(
        self,
        q: ArrayLike,
        qd: ArrayLike,
        tau: ArrayLike,
        dt: float,
        locked: ArrayLike | None = None,
        gravity: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One semi-implicit Euler step: ``qd += dt·qdd; q += dt·qd`` (locked joints stay put)."""
        qdd = self.forward(q, qd, tau, locked, gravity)
        qd_new = np.asarray(qd, dtype=float) + dt * qdd
        if locked is not None:
            qd_new[np.asarray(locked, dtype=bool)] = 0.0
        return np.asarray(q, dtype=float) + dt * qd_new, qd_new


def _crm(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for motion vectors, ``v×``."""
    w = skew(v[:3])
    out = np.zeros((6, 6))
    out[:3, :3] = w
    out[3:, 3:] = w
    out[3:, :3] = skew(v[3:])
    return out


def _crf(v: np.ndarray) -> np.ndarray:
    """Spatial cross product for force vectors, ``v×* = −(v×)ᵀ``."""
    return -_crm(v).T


def _cross_force(v: np.ndarray, h: np.ndarray) -> np.ndarray:
    """``v ×* h`` for a motion vector v = [w; u] and a force vector h = [n; f]: [w×n + u×f; w×f]."""
    w0, w1, w2, u0, u1, u2 = v.tolist()
    n0, n1, n2, f0, f1, f2 = h.tolist()
    return np.array(
        (
            w1 * n2 - w2 * n1 + u1 * f2 - u2 * f1,
            w2 * n0 - w0 * n2 + u2 * f0 - u0 * f2,
            w0 * n1 - w1 * n0 + u0 * f1 - u1 * f0,
            w1 * f2 - w2 * f1,
            w2 * f0 - w0 * f2,
            w0 * f1 - w1 * f0,
        )
    )
