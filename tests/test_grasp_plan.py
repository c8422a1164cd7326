"""The pick behaviour's top grasp (exsce.bdd.run.grasp): the pads land on the object's faces, the approach
points down, every bound of the stroke tested just inside and outside."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from exsce.bdd.run.grasp import NoGrasp, grasp_plan

STROKE = 0.085


@dataclass(frozen=True)
class S:
    kind: str
    size: tuple[float, ...]
    pose: np.ndarray


def yawed(yaw: float, xyz=(0.4, 0.2, 0.8)) -> np.ndarray:
    t = np.eye(4)
    c, s = math.cos(yaw), math.sin(yaw)
    t[:3, :3] = [[c, -s, 0], [s, c, 0], [0, 0, 1]]
    t[:3, 3] = xyz
    return t


@settings(max_examples=60, deadline=None)
@given(
    yaw=st.floats(-math.pi, math.pi),
    sx=st.floats(0.01, 0.3),
    sy=st.floats(0.01, 0.3),
    sz=st.floats(0.01, 0.3),
)
def test_the_pads_land_on_the_narrower_pair_of_faces_of_a_yawed_box(yaw, sx, sy, sz) -> None:
    pose = yawed(yaw)
    box = S("box", (sx, sy, sz), np.eye(4))
    if min(sx, sy) > STROKE:
        with pytest.raises(ValueError, match="wider than the gripper's"):
            grasp_plan("b", [box], pose, STROKE)
        return
    plan = grasp_plan("b", [box], pose, STROKE)
    g = plan.grasp
    np.testing.assert_allclose(g[:3, :3].T @ g[:3, :3], np.eye(3), atol=1e-12)
    assert np.linalg.det(g[:3, :3]) == pytest.approx(1.0)
    np.testing.assert_allclose(g[:3, 2], [0, 0, -1], atol=1e-12)  # approach from above
    np.testing.assert_allclose(g[:3, 3], pose[:3, 3], atol=1e-12)  # at the box's centre
    assert plan.width == pytest.approx(min(sx, sy))
    for side in (-1, 1):  # the pads' contact points, in the box's frame, on a pair of opposite faces
        p = np.linalg.inv(pose) @ np.append(g[:3, 3] + side * plan.width / 2 * g[:3, 1], 1.0)
        k = 0 if sx <= sy else 1
        assert abs(p[k]) == pytest.approx(box.size[k] / 2, abs=1e-9)
        assert abs(p[1 - k]) == pytest.approx(0.0, abs=1e-9)
    np.testing.assert_allclose(plan.pre_grasp[:3, 3], g[:3, 3] + [0, 0, 0.1], atol=1e-12)


@pytest.mark.parametrize(("width", "ok"), [(STROKE - 1e-6, True), (STROKE + 1e-6, False)])
def test_the_stroke_bound_just_inside_and_outside(width, ok) -> None:
    for shape in (S("box", (width, 0.2, 0.1), np.eye(4)), S("cylinder", (width / 2, 0.2), np.eye(4))):
        if ok:
            assert grasp_plan("o", [shape], np.eye(4), STROKE).width == pytest.approx(width)
        else:
            with pytest.raises(NoGrasp, match=r"o: 0\.085 m across its") as exc:
                grasp_plan("o", [shape], np.eye(4), STROKE)
            assert (exc.value.measured, exc.value.bound) == (pytest.approx(width), STROKE)


def test_cylinders_and_spheres_are_grasped_across_the_diameter() -> None:
    up = grasp_plan("bottle", [S("cylinder", (0.03, 0.2), np.eye(4))], yawed(0.3), STROKE)
    assert up.width == pytest.approx(0.06) and up.shape == "cylinder"
    lying = np.eye(4)
    lying[:3, :3] = [[1, 0, 0], [0, 0, -1], [0, 1, 0]]  # its axis along the world's -y... turned about x
    plan = grasp_plan("log", [S("cylinder", (0.03, 0.2), lying)], np.eye(4), STROKE)
    axis = lying[:3, 2]
    assert abs(float(plan.grasp[:3, 1] @ axis)) < 1e-12  # closing across it, not along it
    ball = grasp_plan("ball", [S("sphere", (0.035,), np.eye(4))], np.eye(4), STROKE)
    assert ball.width == pytest.approx(0.07)


def test_the_largest_shape_is_grasped_and_a_shapeless_object_has_no_grasp() -> None:
    small, big = S("box", (0.02, 0.02, 0.02), yawed(0.0, (0, 0, 0.3))), S("box", (0.05, 0.07, 0.1), np.eye(4))
    assert grasp_plan("o", [small, big], np.eye(4), STROKE).width == pytest.approx(0.05)
    with pytest.raises(ValueError, match="o: no box, cylinder or sphere"):
        grasp_plan("o", [S("mesh", (1.0, 1.0, 1.0), np.eye(4))], np.eye(4), STROKE)


def test_a_binding_grasp_is_taken_as_given_in_the_objects_frame() -> None:
    """Position and closing direction in the object's frame, the approach down; no stroke check (too wide)."""
    wide = S("box", (0.2, 0.3, 0.1), np.eye(4))
    pose = yawed(0.5)
    plan = grasp_plan("o", [wide], pose, STROKE, clearance=0.05, at=((0.1, 0.0, 0.05), (1.0, 0.0, 0.0)))
    np.testing.assert_allclose(plan.grasp[:3, 3], (pose @ [0.1, 0.0, 0.05, 1.0])[:3], atol=1e-12)
    np.testing.assert_allclose(plan.grasp[:3, 1] * np.sign(plan.grasp[0, 1]), pose[:3, 0], atol=1e-12)
    np.testing.assert_allclose(plan.grasp[:3, 2], [0, 0, -1], atol=1e-12)
    np.testing.assert_allclose(plan.pre_grasp[:3, 3], plan.grasp[:3, 3] + [0, 0, 0.05], atol=1e-12)
    default = grasp_plan("o", [wide], pose, STROKE, at=((0.0, 0.0, 0.05), None))  # the planner's closing
    np.testing.assert_allclose(abs(default.grasp[:3, 1] @ pose[:3, 0]), 1.0, atol=1e-12)  # the narrower side
    with pytest.raises(ValueError, match="closing direction is vertical"):
        grasp_plan("o", [wide], pose, STROKE, at=((0.0, 0.0, 0.05), (0.0, 0.0, 1.0)))
