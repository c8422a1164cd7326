"""Every published FloorPlan model (v1 and v2) parses, builds, and round-trips through the writer."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exsce.env.geometry import build
from exsce.env.language import load_plan, read_plan
from exsce.env.writer import write

from conftest import reference, reference_glob, research_params

MODELS = reference_glob(
    "floorplan",
    "v1-sesame-project-FloorPlan-DSL/models/examples/*.floorplan",
    "v2-secorolab-FloorPlan-DSL/models/*.fpm",
    "outputs-hbrs-sesame-models/**/input_models/*.floorplan",
    "outputs-hbrs-sesame-models/kitchen/kitchen.floorplan",
)
# Published models whose openings overhang their walls (they remove walls with oversize openings).
NEEDS_CLIP = {"brsu_building_c_with_doors", "brsu_building_c_with_doorways", "office"}


@pytest.mark.parametrize(
    "path", research_params(MODELS), ids=lambda p: "absent" if p is None else "/".join(p.parts[-3:])
)
def test_published_model_builds_and_round_trips(path: Path) -> None:
    reference("floorplan")
    plan = load_plan(path)
    clip = path.stem in NEEDS_CLIP
    geom = build(plan, clip_openings=clip)
    assert geom.walls and all(w.thickness > 0 for w in geom.walls)
    text = write(plan)
    again = read_plan(text, "again", plan.syntax)
    assert write(again) == text
    geom2 = build(again, clip_openings=clip)
    for a, b in zip(geom.walls, geom2.walls, strict=True):
        np.testing.assert_allclose(a.footprint(), b.footprint(), atol=1e-12)


def test_v1_and_v2_hospital_give_the_same_walls_and_doors() -> None:
    """The two syntaxes (bottom- vs centre-anchored openings) map onto one geometry."""
    a = build(load_plan(reference("floorplan", "v1-sesame-project-FloorPlan-DSL/models/examples/hospital.floorplan")))
    b = build(load_plan(reference("floorplan", "v2-secorolab-FloorPlan-DSL/models/hospital.fpm")))
    for wa, wb in zip(a.walls, b.walls, strict=True):
        np.testing.assert_allclose(wa.footprint(), wb.footprint(), atol=1e-12)
    doors_a = {o.name: o.world for o in a.openings if o.kind == "entryway"}
    doors_b = {o.name: o.world for o in b.openings if o.kind == "entryway"}
    assert doors_a.keys() == doors_b.keys() and len(doors_a) == 4
    for name, t in doors_a.items():
        np.testing.assert_allclose(t, doors_b[name], atol=1e-12)


def test_strict_mode_reports_overhanging_openings_of_published_model() -> None:
    from exsce.errors import ModelError

    with pytest.raises(ModelError, match=r"right_corridor_extra_space_wall_removal.*does not fit in wall"):
        build(load_plan(reference("floorplan", "v2-secorolab-FloorPlan-DSL/models/brsu_building_c_with_doors.fpm")))
