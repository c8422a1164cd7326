"""Spatial-algebra primitives and the joint-space mass matrix of a :class:`~exsce.model.RobotModel`
in numpy, for the synthesis stage (the default PD gains, the singular-joint check), which must
not need a C compiler. Everything else that computes dynamics at run time (the mock Gen3, the
targets, users' Python) calls the generated solvers (:func:`exsce.compile`).

Spatial vectors are ``[angular; linear]`` (Featherstone's convention), expressed in each
body's reference frame (see :mod:`exsce.model.index`). The mass matrix is computed by the
composite-rigid-body algorithm (:meth:`Dynamics.mass_matrix`). Bodies attached by fixed
joints are lumped into the moving body that carries them; bodies welded to the root carry no
dynamics.
"""

from __future__ import annotations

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
    """The mass matrix of a model's coordinates (in :meth:`RobotModel.movable_joints` order).

    Mimic joints move with their master's coordinate: with ``G`` the map from the coordinates to
    every moving joint (``q_full = G q + c``), the mass matrix is ``Gᵀ M_full G``.
    """

    def __init__(self, model: RobotModel) -> None:
        from exsce.model.floating import require_supported

        require_supported(
            model, "the numpy reference dynamics (default controller gains, trajectories)", allow_mimic=True
        )
        self.model = model
        self.n = model.dof
        coordinate = {j.name: i for i, j in enumerate(model.movable_joints())}
        g_rows: list[tuple[int, float, float]] = []  # per moving joint: (coordinate, multiplier, offset)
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
            m = joint.mimic
            g_rows.append(
                (coordinate[joint.name], 1.0, 0.0) if m is None else (coordinate[m.joint], m.multiplier, m.offset)
            )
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
        if self.n != len({c for c, _, _ in g_rows}) or len(g_rows) != len(self.parent):
            raise ModelError("dynamics: joint bookkeeping mismatch")
        self.n_full = len(self.parent)
        self.g = np.zeros((self.n_full, self.n))
        for k, (c, mult, _) in enumerate(g_rows):
            self.g[k, c] = mult
        self.offset = np.array([off for _, _, off in g_rows])
        self._prepare()

    # -- kinematics ------------------------------------------------------------------------
    def _prepare(self) -> None:
        """X(q) = P0 + sin(q)·P1 + (1 − cos(q))·P2 (revolute) or P0 + q·P1 (prismatic), stacked."""
        n = self.n_full
        self._p0 = np.zeros((n, 6, 6))
        self._p1 = np.zeros((n, 6, 6))
        self._p2 = np.zeros((n, 6, 6))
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
        self._rev = np.array([not p for p in self.prismatic])

    def _transforms(self, q: np.ndarray) -> np.ndarray:
        s = np.where(self._rev, np.sin(q), q)
        c = np.where(self._rev, 1.0 - np.cos(q), 0.0)
        return self._p0 + s[:, None, None] * self._p1 + c[:, None, None] * self._p2

    # -- dynamics --------------------------------------------------------------------------
    def mass_matrix(self, q: ArrayLike) -> np.ndarray:
        """Joint-space inertia matrix by the composite-rigid-body algorithm (``Gᵀ M_full G``)."""
        q_full = self.g @ np.asarray(q, dtype=float) + self.offset
        m = self._crba(self._transforms(q_full))
        if self.n_full == self.n and not self.offset.any() and np.array_equal(self.g, np.eye(self.n)):
            return m  # no mimic joint: bit for bit the plain CRBA
        return self.g.T @ m @ self.g

    def _crba(self, xs: np.ndarray) -> np.ndarray:
        n = self.n_full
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
