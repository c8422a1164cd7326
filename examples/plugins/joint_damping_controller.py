"""Plugin: a custom controller ``--controller joint-damping``: ``tau = g(q) − d qd``.

It reuses the built-in gravity-compensation sweeps (``gravity_sweeps``) and adds one step
to the inward sweep with a new operator ``ex-joint-damping``. The gain comes from the
controller option ``kd`` (``exsce-gen … --controller joint-damping --kd 2``; default 1).
"""

from __future__ import annotations


def _lower(lw, op):
    g = lw.g
    d = g.const(float(op.params["d"]))
    lw.set(op.args["out"], g.sub(lw.get(op.args["tau"]), g.mul(d, lw.get(op.args["qd"]))))


def register(api):
    from exsce.synth import SolverSpec, Step
    from exsce.synth.controllers import gravity_sweeps

    class JointDampingStep(Step):
        name = "ex-joint-damping"
        visits = ("edges",)

        def __init__(self, d):
            self.d = d

        def edge(self, ctx, joint):
            if not joint.dof:
                return
            out = ctx.data(f"tau_damped_{ctx.ident(joint.name)}", "joint-force", about=joint.name)
            ctx.op(
                "ex-joint-damping",
                {"tau": ctx.board.get("tau", joint.name), "qd": ctx.board.get("qd", joint.name), "out": out},
                {"d": self.d},
                name=f"op_{out}",
                comment=f"{joint.name}: tau - {self.d} qd",
            )
            ctx.board.put("tau", joint.name, out)

    def factory(model, options):
        d = options.get("kd", 1.0)
        d = float(d if not isinstance(d, list) else d[0])
        params = {"gravity": list(options.get("gravity", (0.0, 0.0, -9.81))), "controller": "joint-damping", "d": d}
        return SolverSpec("controller", gravity_sweeps(model, extra_inward=[JointDampingStep(d)]), params)

    api.operator("ex-joint-damping", ("tau", "qd"), ("out",), "out = tau - d qd (params: d)", lower=_lower)
    api.controller("joint-damping", factory, "gravity compensation and viscous joint damping")
