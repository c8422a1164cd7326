"""The synthesis framework: sweeps/steps, blackboard, pruning, IR and JSON-LD export."""

from __future__ import annotations

import json

import numpy as np
import pytest

from exsce.codegen import generate_function
from exsce.codegen.lower import Spatial, register_lowering
from exsce.ir import IR_VERSION, Algorithm, Port
from exsce.model import load_default_model
from exsce.synth import (
    OPERATORS,
    SOLVERS,
    Direction,
    SolverSpec,
    Step,
    Sweep,
    SynthesisError,
    register_operator,
    synthesize,
    synthesize_solver,
)
from exsce.synth.jsonld import ALGO, algorithm_to_jsonld
from exsce.synth.steps import JointStateStep, PoseStep, VelocityStep

from codegen_support import chain_model, compile_model


@pytest.fixture(scope="module")
def gen3():
    return load_default_model()


@pytest.mark.parametrize("solver", SOLVERS)
def test_ir_is_deterministic_and_round_trips(gen3, solver):
    a = synthesize_solver(gen3, solver)
    b = synthesize_solver(gen3, solver)
    assert a.dumps() == b.dumps()
    back = Algorithm.loads(a.dumps())
    assert back.dumps() == a.dumps()
    assert json.loads(a.dumps())["ir-version"] == IR_VERSION
    # code generation from the IR read back is identical
    assert generate_function(back, header="h.h").source == generate_function(a, header="h.h").source


def test_names_come_from_the_model(gen3):
    alg = synthesize_solver(gen3, "rne")
    assert "q_joint_1" in alg.data and "tau_joint_7" in alg.data
    assert "X_half_arm_1_link_shoulder_link" in alg.data
    assert all("uuid" not in n for n in [*alg.data, *alg.operators])
    assert [p.name for p in alg.ports] == ["q", "qd", "qdd", "tau"]


def test_pruning_drops_unused_work(gen3):
    alg = synthesize_solver(gen3, "rne")
    # the root never moves: no inertia, no wrench of the base is computed
    assert f"I_{gen3.root}" not in alg.data and f"f_{gen3.root}" not in alg.data
    # rne does not need poses wrt the root
    assert not any(op.operator == "compose-pose" for op in alg.operators.values())
    fpk = synthesize_solver(gen3, "fpk")
    assert {op.operator for op in fpk.operators.values()} == {"joint-pose", "compose-pose", "output"}
    for algorithm in (alg, fpk):
        produced = set()
        for name in algorithm.schedule:  # every operand is an input, a constant or produced earlier
            op = algorithm.operators[name]
            sig = OPERATORS[op.operator]
            for role in sig.reads:
                if role in op.args:
                    block = algorithm.data[op.args[role]]
                    assert block.role in ("input", "constant") or block.value is not None or block.name in produced
            produced.update(op.args[r] for r in sig.writes)


def test_missing_step_gives_a_clear_error(gen3):
    spec = SolverSpec("broken", [Sweep(Direction.OUTWARD, [JointStateStep(), VelocityStep()])])
    with pytest.raises(SynthesisError, match="no 'pose' for"):
        synthesize(gen3, spec)


def test_jsonld_schedule_trigger_chain(gen3):
    import rdflib

    alg = synthesize_solver(gen3, "rne")
    doc = algorithm_to_jsonld(alg)
    g = rdflib.Graph()
    g.parse(data=json.dumps(doc), format="json-ld")
    algo = rdflib.Namespace(ALGO)
    schedules = list(g.subjects(rdflib.RDF.type, algo.Schedule))
    assert len(schedules) == 1
    chain = list(rdflib.collection.Collection(g, g.value(schedules[0], algo["trigger-chain"])))
    assert [str(x).rsplit("/", 1)[-1] for x in chain] == alg.schedule
    assert json.dumps(algorithm_to_jsonld(alg)) == json.dumps(doc)


# -- a user's own step and operator, without touching core code -------------------------------
register_operator("scale-twist", ("from",), ("to",), "to = factor · from (params: factor)")


@register_lowering("scale-twist")
def _scale_twist(lw, op):
    g = lw.g
    x = lw.get(op.args["from"])
    k = g.const(op.params["factor"])
    lw.set(op.args["to"], Spatial(g.scale(k, x.ang), g.scale(k, x.lin)))


class ToolTwistStep(Step):
    """Outputs twice the twist of one body on the port ``tool_twist``."""

    name = "tool-twist"
    visits = ("nodes",)

    def __init__(self, body: str) -> None:
        self.body = body

    def node(self, ctx, body):
        if body.name == ctx.model.root:
            ctx.port(Port("tool_twist", "out", (6,), "twist", (self.body,)))
        if body.name != self.body:
            return
        out = ctx.data(f"v2_{ctx.ident(body.name)}", "twist", about=body.name)
        ctx.op(
            "scale-twist",
            {"from": ctx.board.get("twist", body.name), "to": out},
            {"factor": 2.0},
            name=f"op_{out}",
            comment=f"{body.name}: 2 v",
        )
        ctx.op("output", {"from": out}, {"port": "tool_twist", "index": []}, name=f"out_{out}")


def test_user_step_and_operator(tmp_path):
    import ctypes
    import subprocess

    model = chain_model([{"axis": (0, 0, 1)}, {"axis": (0, 1, 0), "p": (0.2, 0.0, 0.1)}])
    spec = SolverSpec(
        "tool",
        [Sweep(Direction.OUTWARD, [JointStateStep(("q", "qd")), PoseStep(), VelocityStep(), ToolTwistStep("link2")])],
    )
    alg = synthesize(model, spec, prefix="bot")
    fn = generate_function(alg, header="bot_solvers.h")
    cs = compile_model(model, tmp_path / "std", prefix="bot")
    (tmp_path / "tool.c").write_text(fn.source.replace('#include "bot_solvers.h"', ""))
    lib = tmp_path / "libtool.so"
    subprocess.run(
        [
            "gcc",
            "-std=c99",
            "-Wall",
            "-Wextra",
            "-Werror",
            "-pedantic",
            "-shared",
            "-fPIC",
            str(tmp_path / "tool.c"),
            "-o",
            str(lib),
            "-lm",
        ],
        check=True,
    )
    tool = ctypes.CDLL(str(lib))
    q, qd = np.array([0.3, -0.4]), np.array([1.5, 2.0])
    out = np.zeros(6)
    p = ctypes.POINTER(ctypes.c_double)
    tool.bot_tool(q.ctypes.data_as(p), qd.ctypes.data_as(p), out.ctypes.data_as(p))
    np.testing.assert_allclose(out, 2 * cs.fvk(q, qd)[1], rtol=1e-12, atol=1e-12)
