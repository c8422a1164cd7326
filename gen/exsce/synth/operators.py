"""The operator vocabulary of synthesized algorithms.

Every operator a step emits must be registered here with the names of the arguments
it reads and the ones it writes; synthesis uses this to prune operators whose
results no output needs, and code generation (:mod:`exsce.codegen.lower`) has one
lowering per operator. Users who add operators register them with
:func:`register_operator` (and :func:`exsce.codegen.lower.register_lowering`).

Conventions (the one place they are defined):

* A **pose** ``X`` of frame/body ``C`` with respect to ``P`` holds the rotation whose
  columns are C's axes seen in P and C's origin seen in P (see :mod:`exsce.model.index`).
* **Spatial vectors are angular first, then linear**, each expressed in the reference
  frame of the body they belong to, with the linear part taken at that frame's origin:
  twist ``[ω; v]``, acceleration twist ``[ω̇; a]`` (spatial acceleration, as in
  Featherstone and Pinocchio), wrench ``[n; f]`` (moment about the origin, force).
* **Gravity**: the vector ``g`` is given in the root frame (default ``(0, 0, -9.81)``);
  RNE starts from the base acceleration ``[0; -g]`` (as Pinocchio does), so the
  torques include gravity compensation.
* An **external wrench** on a body is the wrench the environment applies to it,
  expressed in the body's reference frame about its origin (like Pinocchio's ``fext``
  in the joint frame); RNE subtracts it: ``f = I·a + v ×* I·v − f_ext``.
"""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class OperatorSignature:
    """Which arguments an operator reads and which it writes (in-place: both)."""

    name: str
    reads: tuple[str, ...]
    writes: tuple[str, ...]
    doc: str


OPERATORS: dict[str, OperatorSignature] = {}


def register_operator(name: str, reads: tuple[str, ...], writes: tuple[str, ...], doc: str) -> None:
    """Declare an operator (idempotent for an identical declaration)."""
    sig = OperatorSignature(name, tuple(reads), tuple(writes), doc)
    old = OPERATORS.get(name)
    if old is not None and old != sig:
        raise ValueError(f"operator {name!r} already registered with another signature")
    OPERATORS[name] = sig


for _name, _reads, _writes, _doc in [
    (
        "joint-pose",
        ("placement", "q"),
        ("pose",),
        "pose of the child body wrt the parent body: placement · Trans(offset) · Rot(axis, q) "
        "(revolute), placement · Trans(offset + axis q) (prismatic), placement · Trans(offset) (fixed)",
    ),
    ("compose-pose", ("in1", "in2"), ("out",), "out = in1 · in2"),
    ("joint-twist", ("qd",), ("twist",), "S qd: the joint's relative twist in the child frame"),
    ("joint-acceleration-twist", ("qdd",), ("acc",), "S qdd in the child frame"),
    ("bias-acceleration", ("twist", "qd"), ("acc",), "v × (S qd): velocity-product acceleration"),
    (
        "transform-twist-to-distal",
        ("pose", "from"),
        ("to",),
        "motion vector from the parent frame to the child frame (pose = child wrt parent)",
    ),
    (
        "transform-acceleration-twist-to-distal",
        ("pose", "from"),
        ("to",),
        "acceleration twist from the parent frame to the child frame",
    ),
    ("add-twist", ("in1", "in2"), ("out",), "out = in1 + in2"),
    ("add-acceleration-twist", ("in1", "in2"), ("out",), "out = in1 + in2"),
    ("rbi-times-acceleration", ("inertia", "acc"), ("wrench",), "I · a"),
    (
        "rigid-body-wrench",
        ("inertia", "twist", "acc"),
        ("wrench",),
        "I a + v ×* (I v): the wrench that moves the body (Newton-Euler form about the COM)",
    ),
    ("inertial-bias-wrench", ("inertia", "twist"), ("wrench",), "v ×* (I · v)"),
    ("add-wrench", ("in1", "in2"), ("out",), "out = in1 + in2"),
    ("subtract-wrench", ("in1", "in2"), ("out",), "out = in1 − in2"),
    ("accumulate-wrench", ("aggregate", "element"), ("aggregate",), "aggregate += element (in place)"),
    (
        "transform-wrench-to-proximal",
        ("pose", "from"),
        ("to",),
        "wrench from the child frame to the parent frame (pose = child wrt parent)",
    ),
    ("joint-force-from-wrench", ("wrench",), ("force",), "τ = Sᵀ f"),
    (
        "mimic-coordinate",
        ("from",),
        ("out",),
        "a mimic joint's coordinate from its master's: out = multiplier · from + offset (params; offset 0 for "
        "velocities and accelerations)",
    ),
    (
        "add-scaled-joint-force",
        ("in1", "in2"),
        ("out",),
        "out = in1 + multiplier · in2: a mimic joint's force added to its master's coordinate (params: multiplier)",
    ),
    ("output", ("from",), (), "write a block to an element of an output port (params: port, index)"),
]:
    register_operator(_name, _reads, _writes, _doc)


# -- dynamics: articulated-body algorithm, composite inertias, Jacobians, controllers --------
#
# * An **articulated (or composite) inertia** is a symmetric 6×6 matrix acting on
#   [angular; linear] motion vectors and giving [moment; force] wrenches, in the body's
#   reference frame about its origin (``quantity "articulated-inertia"``, value
#   ``{"matrix": rows}``).
# * The **end-frame Jacobian** (solver ``jacobian``) is Pinocchio's
#   ``LOCAL_WORLD_ALIGNED`` Jacobian of the end frame: columns per joint coordinate, rows
#   **angular first** ``[ω; v]`` (Pinocchio orders them linear first), both expressed in
#   the root frame's axes, v the velocity of the end frame's origin.
for _name, _reads, _writes, _doc in [
    (
        "transform-articulated-inertia-to-proximal",
        ("pose", "from"),
        ("to",),
        "Xᵀ I X: a 6×6 inertia from the child frame to the parent frame (pose = child wrt parent)",
    ),
    ("accumulate-articulated-inertia", ("aggregate", "element"), ("aggregate",), "aggregate += element (in place)"),
    (
        "transform-rigid-body-inertia-to-proximal",
        ("pose", "from"),
        ("to",),
        "a rigid-body inertia (mass, first moment, rotational inertia about the origin) from the child frame "
        "to the parent frame: h' = R h + m p, I' = R I Rᵀ − [p]×[R h]× − [R h]×[p]× − m [p]×²",
    ),
    ("accumulate-rigid-body-inertia", ("aggregate", "element"), ("aggregate",), "aggregate += element (in place)"),
    (
        "articulated-joint-projection",
        ("inertia", "bias", "acc", "tau"),
        ("U", "d_inv", "u", "inertia_out", "bias_out"),
        "ABA inward step of a 1-DoF joint: U = I S, D = Sᵀ U, u = τ − Sᵀ p, "
        "Iᵃ = I − U Uᵀ / D, pᵃ = p + Iᵃ c + U u / D (acc = c, the bias acceleration)",
    ),
    (
        "articulated-joint-acceleration",
        ("U", "d_inv", "u", "acc"),
        ("qdd",),
        "ABA outward step of a 1-DoF joint: qdd = (u − Uᵀ a') / D",
    ),
    (
        "inertia-times-motion-subspace",
        ("inertia",),
        ("wrench",),
        "F = I S (S from the joint's axis; I a rigid-body or a 6×6 inertia)",
    ),
    (
        "jacobian-column",
        ("pose", "end"),
        ("column",),
        "LOCAL_WORLD_ALIGNED Jacobian column [ω; v] of a joint (pose: its child body wrt the root; "
        "end: the end frame wrt the root)",
    ),
    ("output-column", ("from",), (), "write a 6-vector to column params.column of a (6, n) output port"),
    (
        "joint-pd",
        ("q", "qd", "tau", "q_ref", "qd_ref", "kp", "kd"),
        ("out",),
        "out = tau + kp (q_ref − q) + kd (qd_ref − qd) (kp, kd: run-time parameters)",
    ),
    (
        "cartesian-damping-wrench",
        ("twist", "max_force", "max_velocity"),
        ("wrench",),
        "damping wrench at a point p of a body (body frame), saturated: with v_p = v + ω × p, "
        "f = −F v_p / max(|v_p| (1 + 2⁻²⁰), v_max) (= −(F / v_max) v_p below v_max, |f| < F always), "
        "moment p × f (params: point; max_force F, max_velocity v_max: run-time scalars)",
    ),
    (
        "cartesian-impedance-wrench",
        (
            "pose",
            "body_pose",
            "twist",
            "pose_ref",
            "twist_ref",
            "k_lin",
            "d_lin",
            "k_ang",
            "d_ang",
            "max_force",
            "max_moment",
        ),
        ("wrench",),
        "saturated impedance wrench [m; f] of a frame, root axes, about the frame's origin "
        "(pose: frame wrt root; body_pose, twist: its body's pose wrt root and twist; pose_ref: 12 numbers, "
        "rotation column-major then position; twist_ref [ω*; v*]): with K x = R (k ∘ (Rᵀ x)) (diagonal "
        "gains in the frame's axes), f = K_lin (p* − p) + D_lin (v* − v), m = K_ang e_o + D_ang (ω* − ω), "
        "e_o = Σ rᵢ × r*ᵢ / √max(1 + Σ rᵢ·r*ᵢ, δ) (rᵢ, r*ᵢ the columns of R, R*), each of f, m scaled by "
        "min(1, limit / ((1 + 2⁻²⁰) |·|)) (params: point, the frame's position in the body)",
    ),
    (
        "jacobian-gram-accumulate",
        ("aggregate", "column"),
        ("aggregate",),
        "aggregate += c cᵀ (a symmetric 6×6 matrix, J Jᵀ summed over the columns c of J; in place)",
    ),
    (
        "jacobian-torque-accumulate",
        ("aggregate", "column", "torque"),
        ("aggregate",),
        "aggregate += c τ (a 6-vector, J τ summed over the joints; in place)",
    ),
    (
        "null-space-wrench",
        ("wrench", "gram", "rhs", "lambda"),
        ("out",),
        "out = w − (G + λ² I)⁻¹ b (G = J Jᵀ, b = J τ_ns; so Jᵀ out + τ_ns = Jᵀ w + N τ_ns with the damped "
        "projector N = I − Jᵀ (J Jᵀ + λ² I)⁻¹ J; LDLᵀ unrolled, pivots clamped at 1e-30)",
    ),
    (
        "cartesian-joint-torque",
        ("tau", "column", "wrench", "posture"),
        ("out",),
        "out = tau + cᵀ w + posture (c: the joint's Jacobian column)",
    ),
]:
    register_operator(_name, _reads, _writes, _doc)
