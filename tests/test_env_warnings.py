"""What ``exsce-env`` tells the user about a plan it changes or refuses: renumbered walls, the clip hint."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from exsce.env.cli import main
from exsce.env.geometry import HINT, build
from exsce.env.language import read_plan
from exsce.errors import ModelError

POLYGON = """Floor plan: t
    Space a:
        shape: Polygon points:[{points}]
        location:
            from: world
            to: this
            pose:
                translation: x: 1.0 m, y: 2.0 m
                rotation: 0 deg
{more}    Default values:
        Wall thickness: 0.2 m
        Wall height: 2.5 m
"""
#: a 2 m square written counter-clockwise from its top-left corner, with a fifth point on its top edge
CCW = [(-1.0, 1.0), (-1.0, -1.0), (1.0, -1.0), (1.0, 1.0), (0.0, 1.0)]


def _plan(points: list[tuple[float, float]], more: str = "") -> str:
    return POLYGON.format(points=", ".join(f"({x} m, {y} m)" for x, y in points), more=more)


def test_a_counter_clockwise_space_warns_naming_its_new_first_wall(tmp_path: Path, capsys) -> None:
    plan = tmp_path / "t.floorplan"
    plan.write_text(_plan(CCW))
    assert main(["validate", str(plan)]) == 0
    err = capsys.readouterr().err
    assert (
        f"exsce-env: warning: {plan}:2:5: a: its points run counter-clockwise; exsce reverses them (point 0 stays "
        "first), so its walls are renumbered: a.walls[0] is now the wall from point 0 (-1, 1) to point 4 (0, 1) "
        "(walls[i] is the one written as walls[4-i])\n"
    ) in err
    wall = build(read_plan(plan.read_text(), "t", "v1")).spaces[0].walls[0]
    ends = wall.world[:3, :3] @ np.array([[-wall.length / 2, 0, 0], [wall.length / 2, 0, 0]]).T + wall.world[:3, 3:]
    np.testing.assert_allclose(ends[:2].T, [[0.0, 3.0], [1.0, 3.0]], atol=1e-12)  # point 0, point 4 (+ x 1, y 2)
    plan.write_text(_plan([CCW[0], *CCW[:0:-1]]))  # the same square clockwise: nothing to say
    assert main(["validate", str(plan)]) == 0
    assert "warning" not in capsys.readouterr().err


DOOR = """    Entryway door:
        in: a.walls[0]
        shape: Rectangle width={w} m, height={h} m
        pose:
            translation: x: {x} m, y: 0.0 m, z: 0.0 m
            rotation: 0.0 deg
"""
#: the square's walls[0] (after the reversal: point 0 to point 4) spans x -0.5..0.5 m at full depth, 2.5 m high;
#: at point 0 it mitres into a corner (wall material to x -0.7), at point 4 it meets a collinear wall square.
#: 0.2 m wide doors: x centre ±0.59 overruns an end by 0.09 m (clipping leaves 0.01 m), ±0.61 lies beyond it
#: (in the corner, or in the next wall), 0.9 beyond any material; as high as the wall, or 1 cm higher.
CASES = [(0.0, 2.51), *((x, h) for x in (0.59, -0.59) for h in (2.5, 2.51)), (0.61, 2.5), (-0.61, 2.5), (0.9, 2.5)]


@pytest.mark.parametrize(("x", "h"), CASES)
def test_the_clip_hint_appears_exactly_when_clipping_builds_the_plan(x: float, h: float) -> None:
    text = _plan(CCW, DOOR.format(w=0.2, h=h, x=x))
    with pytest.raises(ModelError) as err:
        build(read_plan(text, "t", "v1"))
    (problem,) = err.value.problems
    assert problem.node == "door" and problem.message.startswith("opening (x")
    hinted = HINT in problem.message
    try:
        g = build(read_plan(text, "t", "v1"), clip_openings=True)
    except ModelError as exc:
        clipped = False
        assert HINT not in exc.problems[0].message  # the option is on: never suggested again
    else:
        clipped = True
        (cut,) = g.spaces[0].walls[0].cuts
        assert 0 < cut.x1 - cut.x0 < 0.2 and cut.x0 >= -0.5 - 1e-9 and cut.x1 <= 0.5 + 1e-9  # within the full depth
    assert hinted == clipped == (h == 2.5 and abs(x) < 0.6), problem.message
