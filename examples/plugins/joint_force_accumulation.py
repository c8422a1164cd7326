"""Plugin: the joint-force accumulation step of the original tutorial (``MySolverStep``).

It adds a further joint-force source to the controller's command: ``tau ← tau + extra``
with ``extra`` a constant per joint (here 0.5 N·m on the first movable joint, e.g. a
motor's cogging compensation or a deliberate test disturbance). It shows

* a new operator (``ex-accumulate-joint-force``: reads ``aggregate`` and ``element``,
  writes ``aggregate``) and its lowering on symbolic scalars (no hand-written C);
* a step that visits the edges (joints) of the inward sweep, declares a constant data
  block per joint and emits the operator, reading and writing the blackboard slot ``tau``.

Use: ``exsce-gen --target sim --plugin examples/plugins/joint_force_accumulation.py``.
With gravity compensation the first joint then accelerates (≈ 0.5 N·m / its inertia).
"""

from __future__ import annotations

EXTRA_TORQUE = 0.5  # N·m (or N) on the first movable joint


def _lower(lw, op):
    g = lw.g
    lw.set(op.args["aggregate"], g.add(lw.get(op.args["aggregate"]), lw.get(op.args["element"])))


def register(api):
    from exsce.synth import Step

    class JointForceAccumulationStep(Step):
        name = "ex-joint-force-accumulation"
        visits = ("edges",)

        def edge(self, ctx, joint):
            if not joint.dof or ctx.coordinate[joint.name] != 0:
                return
            j = ctx.ident(joint.name)
            extra = ctx.constant(f"tau_extra_{j}", "joint-force", EXTRA_TORQUE, about=joint.name)
            ctx.op(
                "ex-accumulate-joint-force",
                {"aggregate": ctx.board.get("tau", joint.name), "element": extra},
                name=f"op_ex_accumulate_{j}",
                comment=f"{joint.name}: tau += {EXTRA_TORQUE} (plugin joint_force_accumulation)",
            )

    api.operator(
        "ex-accumulate-joint-force",
        reads=("aggregate", "element"),
        writes=("aggregate",),
        doc="aggregate += element (joint forces, in place)",
        lower=_lower,
    )
    api.step(JointForceAccumulationStep())
