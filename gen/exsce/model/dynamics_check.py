"""Is forward dynamics defined? Joints about which the moved bodies have no inertia.

The articulated-body algorithm divides, for every joint, by ``D = Sᵀ Iᴬ S``: the
inertia the bodies the joint moves oppose to its motion (with the joints beyond it
free). ``D = 0`` for every configuration when those bodies are massless (URDF links
without ``<inertial>``), when their mass lies on the joint's axis (point masses), or
when joints further out can take up the whole motion (two coaxial joints with a
massless link between them). The joint-space mass matrix is then singular
(``det M = ∏ D``) and forward dynamics is undefined; kinematics, inverse dynamics
(RNE, gravity), the Jacobian and the mass matrix itself (CRBA) are not affected.

``D`` is computed numerically at two generic configurations, in each joint's own
frame (so rounding stays relative to the size of the moved subtree), and a joint is
reported only when ``D`` vanishes at both: a matrix singular at some special ``q``
only is not what this finds.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass
from typing import TYPE_CHECKING

from exsce.errors import Problem, Severity
from exsce.model.index import Joint, JointType, RobotModel

if TYPE_CHECKING:
    import numpy as np

# numpy and the numeric helpers are imported by the functions that compute: generating the
# embedded model's solvers asks only for the check's known result (start-up time).

#: ``D`` below this fraction of the moved subtree's own inertia scale counts as zero.
RELATIVE_TOLERANCE = 1e-12
_SEEDS = (20261217, 8)


@dataclass(frozen=True)
class SingularJoint:
    """A joint about (or along) whose axis the bodies it moves have no inertia."""

    joint: str
    type: JointType
    moved: tuple[str, ...]  # the bodies the joint moves (its subtree), in model order
    massless: bool  # every moved body is massless

    def cause(self, name: Callable[[str], str] = str) -> str:
        """The reason in user words, naming the moved bodies with ``name(body)``."""
        shown = [name(b) for b in self.moved[:6]]
        more = f" and {len(self.moved) - 6} more" if len(self.moved) > 6 else ""
        bodies = ", ".join(shown) + more
        if self.massless:
            what = f"the bodies it moves ({bodies}) are all massless (no inertial)"
        elif self.type is JointType.FLOATING:
            what = f"the bodies it moves ({bodies}) have a singular spatial inertia (a point mass, or mass on a line)"
        else:
            where = "about" if self.type is JointType.REVOLUTE else "along"
            what = f"the bodies it moves ({bodies}) have no inertia {where} its axis"
        return f"{what}, so forward dynamics (ABA) is undefined (the mass matrix is singular)"


def _spatial_inertia(model: RobotModel, body: str) -> np.ndarray:
    """6×6 inertia [angular; linear] of ``body`` about its reference frame's origin."""
    import numpy as np

    from exsce.model.rigid_body import spatial_inertia

    inertia = model.body(body).inertia
    if inertia is None or inertia.mass <= 0.0:
        return np.zeros((6, 6))
    return spatial_inertia(
        inertia.mass, np.asarray(inertia.com, dtype=float), np.asarray(inertia.rotational, dtype=float)
    )


def _to_parent(joint: Joint, q: float) -> np.ndarray:
    """Motion transform from the parent's coordinates to the child's (``ᶜX_p``)."""
    import numpy as np

    from exsce.model.geometry import axis_rotation
    from exsce.model.rigid_body import plucker

    axis = np.asarray(joint.axis, dtype=float)
    pose = joint.placement.matrix()
    step = np.eye(4)
    step[:3, 3] = np.asarray(joint.offset, dtype=float)
    motion = np.eye(4)
    if joint.type is JointType.REVOLUTE:
        motion[:3, :3] = axis_rotation(axis, q)
    elif joint.type is JointType.PRISMATIC:
        motion[:3, 3] = axis * q
    t = pose @ step @ motion
    return plucker(t[:3, :3], t[:3, 3])


def _subspace(joint: Joint) -> np.ndarray:
    import numpy as np

    axis = np.asarray(joint.axis, dtype=float)
    return np.r_[axis, np.zeros(3)] if joint.type is JointType.REVOLUTE else np.r_[np.zeros(3), axis]


def _zero_pivots(model: RobotModel, q: np.ndarray) -> set[str]:
    """Joints whose ``D`` vanishes at configuration ``q`` (one ABA inward pass)."""
    import numpy as np

    coordinate = {j.name: i for i, j in enumerate(model.movable_joints())}
    angle = {j.name: float(q[i]) for j, i in ((j, coordinate[j.name]) for j in model.movable_joints())}
    for j in model.mimic_joints():  # a mimic joint moves with its master (its pivot is checked as a joint's)
        assert j.mimic is not None
        angle[j.name] = j.mimic.multiplier * angle[j.mimic.joint] + j.mimic.offset
    articulated = {b.name: _spatial_inertia(model, b.name) for b in model.bodies}
    composite = {name: m.copy() for name, m in articulated.items()}
    zero = set()
    for joint in reversed(model.joints):
        ia, ic = articulated[joint.child], composite[joint.child]
        passed = ia
        if joint.type is JointType.FLOATING:
            # six coordinates at once: D = Iᴬ itself, which must be regular; nothing passes to the root
            scale = max(abs(float(np.trace(ic[:3, :3]))), abs(float(ic[3, 3])))
            if scale == 0.0 or float(np.min(np.abs(np.linalg.eigvalsh(ia)))) <= RELATIVE_TOLERANCE * scale:
                zero.add(joint.name)
            continue
        if joint.dof:
            s = _subspace(joint)
            d = float(s @ ia @ s)
            # the subtree's own scale: its rotational inertia about the joint, or its mass
            scale = abs(float(np.trace(ic[:3, :3])) if joint.type is JointType.REVOLUTE else float(ic[3, 3]))
            if abs(d) <= RELATIVE_TOLERANCE * scale or scale == 0.0:
                zero.add(joint.name)
            else:
                u = ia @ s
                passed = ia - np.outer(u, u) / d
        x = _to_parent(joint, angle.get(joint.name, 0.0))
        articulated[joint.parent] = articulated[joint.parent] + x.T @ passed @ x
        composite[joint.parent] = composite[joint.parent] + x.T @ ic @ x
    return zero


def _moved_bodies(model: RobotModel, joint: Joint) -> tuple[str, ...]:
    moved = {joint.child}
    for j in model.joints:  # depth-first order: parents come first
        if j.parent in moved:
            moved.add(j.child)
    return tuple(b.name for b in model.bodies if b.name in moved)


#: Results already known, by model (value-equal models share them; models are immutable).
_KNOWN: weakref.WeakKeyDictionary[RobotModel, tuple[SingularJoint, ...]] = weakref.WeakKeyDictionary()


def remember_regular(model: RobotModel) -> None:
    """Record that ``model`` has no singular joint (the pre-built embedded index knows it)."""
    _KNOWN[model] = ()


def singular_joints(model: RobotModel) -> list[SingularJoint]:
    """The joints about which the bodies they move have no inertia (in coordinate order)."""
    known = _KNOWN.get(model)
    if known is not None:
        return list(known)
    result = _singular_joints(model)
    _KNOWN[model] = tuple(result)
    return result


def _singular_joints(model: RobotModel) -> list[SingularJoint]:
    import numpy as np

    if model.dof == 0:
        return []
    found: set[str] | None = None
    for seed in _SEEDS:
        rng = np.random.default_rng(seed)
        q = rng.uniform(-2.5, 2.5, size=model.dof)
        zero = _zero_pivots(model, q)
        found = zero if found is None else found & zero
    result = []
    for joint in model.movable_joints():
        if joint.name in (found or set()):
            moved = _moved_bodies(model, joint)
            massless = all(
                model.body(b).inertia is None or model.body(b).inertia.mass <= 0.0  # type: ignore[union-attr]
                for b in moved
            )
            result.append(SingularJoint(joint.name, joint.type, moved, massless))
    return result


#: What a load warning adds after the cause: what exsce does about it.
GENERATION_NOTE = "; generated libraries leave ABA out, and the sim and kinova_gen3 targets, which need it, fail"


def forward_dynamics_problems(
    model: RobotModel,
    where: Callable[[Joint], tuple[str, str]],
    body_name: Callable[[str], str] = str,
    severity: Severity = Severity.WARNING,
    note: str = GENERATION_NOTE,
) -> list[Problem]:
    """One problem per singular joint: ``file: node: cause<note>`` with ``(file, node) = where(joint)``."""
    problems = []
    for s in singular_joints(model):
        file, node = where(model.joint(s.joint))
        problems.append(Problem(file, node, s.cause(body_name) + note, severity))
    return problems
