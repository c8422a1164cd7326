"""cmake/ExsceGenerate.cmake: a user's CMake project regenerates the solver when the model changes."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

from exsce.model.urdf_writer import model_to_urdf

from codegen_support import chain_model

REPO = Path(__file__).resolve().parents[1]

CMAKELISTS = """
cmake_minimum_required(VERSION 3.16)
project(user_firmware C)
include({cmake}/ExsceGenerate.cmake)
exsce_generate(robot URDF robot.urdf SOLVER gravity GENERATOR {python} -m exsce.cli)
add_executable(app app.c)
set_target_properties(app PROPERTIES C_STANDARD 99)
target_link_libraries(app PRIVATE robot)
"""

APP = """
#include <stdio.h>
#include "user_bot_solvers.h"
int main(void)
{
    double q[USER_BOT_DOF] = {0.3, -0.2}, tau[USER_BOT_DOF];
    user_bot_gravity(q, tau);
    printf("%.17g %.17g\\n", tau[0], tau[1]);
    return 0;
}
"""


def _urdf(mass: float) -> str:
    model = chain_model([{"axis": (0, 1, 0)}, {"axis": (0, 1, 0), "p": (0.0, 0.0, 0.3), "mass": mass}], name="user_bot")
    return model_to_urdf(model, continuous_as_revolute=True)


def test_exsce_generate_regenerates_on_model_change(tmp_path):
    src = tmp_path / "src"
    src.mkdir()
    (src / "CMakeLists.txt").write_text(CMAKELISTS.format(cmake=REPO / "cmake", python=sys.executable))
    (src / "app.c").write_text(APP)
    (src / "robot.urdf").write_text(_urdf(1.0))
    build = tmp_path / "build"
    subprocess.run(["cmake", "-S", str(src), "-B", str(build)], check=True, capture_output=True, text=True)
    subprocess.run(["cmake", "--build", str(build)], check=True, capture_output=True, text=True)
    first = subprocess.run([str(build / "app")], check=True, capture_output=True, text=True).stdout
    (src / "robot.urdf").write_text(_urdf(3.0))
    r = subprocess.run(["cmake", "--build", str(build)], capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr
    second = subprocess.run([str(build / "app")], check=True, capture_output=True, text=True).stdout
    assert first != second
    t1, t2 = (float(x) for x in second.split())
    assert abs(t2) > 0.0 and abs(t1) > 0.0
