"""Public legged robots and humanoids (example-robot-data, not shipped) on a floating base against
Pinocchio's ``buildModelFromUrdf(urdf, JointModelFreeFlyer())``: coordinates, masses, mass matrix and
inverse dynamics of the imported index (through the oracle) at random configurations."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exsce.model import JointType, load_model
from exsce.model.urdf_writer import model_to_urdf

from codegen_support import pin_oracle, random_state
from conftest import example_robot

pin = pytest.importorskip("pinocchio")

#: quadrupeds (solo12: 12 joints, anymal: 12), humanoids (talos: 32 joints and a gripper each, g1: 29)
LEGGED = [
    "solo_description/robots/solo12.urdf",
    "anymal_b_simple_description/robots/anymal.urdf",
    "talos_data/robots/talos_reduced.urdf",
    "g1_description/urdf/g1_29dof_rev_1_0.urdf",
]


robot = example_robot


@pytest.mark.parametrize("path", LEGGED)
def test_legged_robot_on_a_floating_base_matches_pinocchio(path: str, tmp_path: Path) -> None:
    urdf = robot(path)
    # anymal's base has a degenerate inertia; talos' grippers write <mimic> on fixed joints (ignored)
    ours = load_model(urdf=urdf, floating_base=True, allow_nonphysical_inertia=True).model
    assert ours.is_floating and ours.joints[0].type is JointType.FLOATING
    # Pinocchio reads continuous joints as (cos, sin) pairs: give it the same tree with revolute ones
    fixed_urdf = tmp_path / "fixed.urdf"
    fixed = load_model(urdf=urdf, allow_nonphysical_inertia=True).model
    fixed_urdf.write_text(model_to_urdf(fixed, continuous_as_revolute=True), encoding="utf-8")
    theirs = pin.buildModelFromUrdf(str(fixed_urdf), pin.JointModelFreeFlyer())
    direct = pin.buildModelFromUrdf(str(urdf), pin.JointModelFreeFlyer())
    assert (ours.nq, ours.nv) == (theirs.nq, theirs.nv)
    assert ours.nv == direct.nv and ours.nv == fixed.nv + 6
    assert ours.total_mass == pytest.approx(pin.computeTotalMass(direct), rel=1e-12)
    oracle = pin_oracle(ours)
    data = theirs.createData()
    rng = np.random.default_rng(11)
    for _ in range(3):
        q, qd, qdd = random_state(ours, rng, scale=1.0)
        m = pin.crba(theirs, data, q)
        m = np.triu(m) + np.triu(m, 1).T
        scale = float(np.abs(m).max())
        np.testing.assert_allclose(oracle.crba(q), m, atol=1e-9 * scale)
        tau = pin.rnea(theirs, data, q, qd, qdd)
        np.testing.assert_allclose(oracle.rne(q, qd, qdd), tau, atol=1e-9 * float(np.abs(tau).max()))


def test_urdf_with_a_floating_root_joint_matches_pinocchio(tmp_path: Path) -> None:
    """A legged robot whose URDF itself has the floating joint (world -> base) imports as floating."""
    fixed = load_model(urdf=robot("solo_description/robots/solo12.urdf")).model
    text = model_to_urdf(fixed, continuous_as_revolute=True).replace(
        "</robot>",
        f'<link name="world"/><joint name="base_free" type="floating"><parent link="world"/>'
        f'<child link="{fixed.root}"/></joint></robot>',
    )
    path = tmp_path / "solo12_floating.urdf"
    path.write_text(text, encoding="utf-8")
    ours = load_model(urdf=path).model
    theirs = pin.buildModelFromUrdf(str(path))
    assert theirs.joints[1].shortname() == "JointModelFreeFlyer"
    assert ours.joints[0].name == "base_free" and (ours.nq, ours.nv) == (theirs.nq, theirs.nv) == (19, 18)
    q, qd, qdd = random_state(ours, np.random.default_rng(2))
    data = theirs.createData()
    np.testing.assert_allclose(pin_oracle(ours).rne(q, qd, qdd), pin.rnea(theirs, data, q, qd, qdd), atol=1e-9)
