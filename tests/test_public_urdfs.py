"""URDFs of common public robots (from example-robot-data, not shipped) against Pinocchio."""

from __future__ import annotations

import numpy as np
import pytest

from exsce.errors import ModelError
from exsce.model import JointType, load_model
from exsce.model.dynamics_check import singular_joints

from conftest import example_robot

pin = pytest.importorskip("pinocchio")

#: serial arms, a hand-with-fingers arm, and branched trees (baxter: two arms; solo: four legs)
ROBOTS = [
    "ur_description/urdf/ur5_robot.urdf",
    "panda_description/urdf/panda.urdf",
    "z1_description/urdf/z1.urdf",
    "so_arm_description/urdf/so100.urdf",
    "kinova_description/robots/kinova.urdf",
    "talos_data/robots/talos_left_arm.urdf",
    "double_pendulum_description/urdf/double_pendulum.urdf",
    "finger_edu_description/robots/finger_edu.urdf",
    "baxter_description/urdf/baxter.urdf",
    "solo_description/robots/solo.urdf",
]


robot = example_robot


def pinocchio_joint_types(model) -> dict[JointType, int]:
    """Joints by type; mimic joints (``JointModelMimic``) are not counted."""
    counts = {JointType.REVOLUTE: 0, JointType.PRISMATIC: 0}
    for joint in list(model.joints)[1:]:
        name = joint.shortname()
        if name == "JointModelMimic":
            continue
        if "Revolute" in name or name.startswith("JointModelR"):
            counts[JointType.REVOLUTE] += 1
        elif "Prismatic" in name or name.startswith("JointModelP"):
            counts[JointType.PRISMATIC] += 1
        else:
            raise AssertionError(f"unexpected Pinocchio joint {name}")
    fixed = sum(1 for f in model.frames if f.type == pin.FrameType.FIXED_JOINT)
    counts[JointType.FIXED] = fixed - 1  # Pinocchio also lists the root link's own frame
    return counts


@pytest.mark.parametrize("path", ROBOTS)
def test_import_matches_pinocchio(path: str) -> None:
    urdf = robot(path)
    ours = load_model(urdf=urdf).model
    # <mimic> joints follow their master (panda's second finger): Pinocchio's mimic=True reads them alike
    theirs = pin.buildModelFromUrdf(str(urdf), mimic=bool(ours.mimic_joints()))
    assert ours.dof == theirs.nv
    types = pinocchio_joint_types(theirs)
    for jtype, count in types.items():
        assert sum(1 for j in ours.joints if j.type is jtype and j.mimic is None) == count, jtype
    assert len(ours.mimic_joints()) == sum(1 for j in theirs.joints if j.shortname() == "JointModelMimic")
    assert ours.total_mass == pytest.approx(pin.computeTotalMass(theirs), rel=1e-12)


def test_branched_tree_is_a_tree() -> None:
    ours = load_model(urdf=robot("baxter_description/urdf/baxter.urdf")).model
    branching = [b.name for b in ours.bodies if len(ours.children(b.name)) > 1]
    assert branching, "baxter has branches"


def test_nonphysical_public_inertia_is_reported() -> None:
    """allegro_right_hand writes an inertia that violates the triangle inequality."""
    urdf = robot("allegro_hand_description/urdf/allegro_right_hand.urdf")
    with pytest.raises(ModelError) as err:
        load_model(urdf=urdf)
    assert "link 'link_3.0'" in err.value.render()
    assert "triangle inequality" in err.value.render()
    assert "--allow-nonphysical-inertia" in err.value.render()
    # on request it loads, with the problem reported as a warning, and matches Pinocchio
    result = load_model(urdf=urdf, allow_nonphysical_inertia=True)
    assert any("link 'link_3.0'" in w.node and "triangle" in w.message for w in result.warnings)
    theirs = pin.buildModelFromUrdf(str(urdf))
    assert result.model.dof == theirs.nv
    assert result.model.total_mass == pytest.approx(pin.computeTotalMass(theirs), rel=1e-12)


@pytest.mark.parametrize("path", [*ROBOTS, "romeo_description/urdf/romeo.urdf"])
def test_singular_joints_match_the_rank_of_pinocchios_mass_matrix(path: str) -> None:
    """The joints exsce reports as having no inertia about their axis are the rank deficit of M(q)."""
    urdf = robot(path)
    ours = load_model(urdf=urdf, allow_nonphysical_inertia=True, mimic="independent").model
    theirs = pin.buildModelFromUrdf(str(urdf))
    data = theirs.createData()
    q = np.random.default_rng(5).uniform(-1.0, 1.0, size=theirs.nq)
    m = pin.crba(theirs, data, q)
    m = np.triu(m) + np.triu(m, 1).T
    rank = np.linalg.matrix_rank(m, tol=1e-12 * float(np.abs(m).max()))
    assert theirs.nv - rank == len(singular_joints(ours))


def test_public_urdfs_use_only_known_elements() -> None:
    """The URDF vocabulary check does not flag what these files legitimately use."""
    for path in (
        "ur_description/urdf/ur5_robot.urdf",
        "z1_description/urdf/z1.urdf",
        "baxter_description/urdf/baxter.urdf",
    ):
        warnings = load_model(urdf=robot(path)).warnings
        assert not [w for w in warnings if "unknown" in w.message or "no <inertial>" in w.message], path
