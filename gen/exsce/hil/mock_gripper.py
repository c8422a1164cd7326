"""The mock Gen3's gripper: the generated gripper stage (``<prefix>_gripper.c``, exsce.codegen.gripper), compiled
with the C compiler into a small shared library and called through ctypes, so the mock's fingers follow the same
law (rate-limited reference, PD, force clamp, stall = object detected) as on the sim and mujoco targets; no
second implementation.

:class:`MockGripper` holds the gripper's state: ``command(opening, speed, force)``, then per step
``update(q, qd)`` -> the finger force (N) of the master finger's coordinate, and the feedback ``opening``,
``force`` and ``detected`` of the last update. Without a command it holds the opening it started at.

On the wire (the gripper channel, :class:`exsce.hil.wire.GripperFrame`) the values are Kortex's percentages:
position 0 % = open .. 100 % = closed, velocity % of the maximum speed, force % of the maximum force
(squeezing positive); :meth:`MockGripper.take` and :meth:`MockGripper.feedback` convert.
"""

from __future__ import annotations

import ctypes
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

from exsce.errors import UsageError
from exsce.hil import wire
from exsce.model.gripper import GripperSpec
from exsce.model.index import RobotModel

#: the accessors the library adds to the generated stage (the struct stays the generated code's)
_WRAPPER = """#include <stdlib.h>
#include "{p}_gripper.h"
size_t mg_size(void) {{ return sizeof({p}_gripper); }}
double mg_applied(const {p}_gripper *g) {{ return g->applied; }}
int mg_detected(const {p}_gripper *g) {{ return g->detected; }}
double mg_ref(const {p}_gripper *g) {{ return g->ref; }}
"""
_PREFIX = "mockgrip"


def _library(model: RobotModel, spec: GripperSpec, step: float) -> Path:
    """The compiled stage for (model, spec): built once per content under the user's temporary folder."""
    from exsce.codegen.gripper import gripper_files

    files = gripper_files(model, spec, _PREFIX, f"{_PREFIX}_solvers.h")
    files["src/wrapper.c"] = _WRAPPER.format(p=_PREFIX)
    digest = hashlib.sha256(repr(sorted(files.items())).encode()).hexdigest()[:16]
    folder = Path(tempfile.gettempdir()) / f"exsce-mock-gripper-{os.getuid()}" / digest
    lib = folder / "libmockgripper.so"
    if lib.is_file():
        return lib
    cc = os.environ.get("CC") or shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        raise UsageError("the mock's gripper needs a C compiler (cc)")
    work = Path(tempfile.mkdtemp(prefix="build-", dir=_mkdir(folder.parent)))
    for rel, text in files.items():
        (work / Path(rel).name).write_text(text)
    out = work / lib.name
    r = subprocess.run(
        [cc, "-std=c99", "-O2", "-shared", "-fPIC", "-o", str(out), str(work / f"{_PREFIX}_gripper.c"),
         str(work / "wrapper.c"), "-I", str(work), "-lm"],
        capture_output=True, text=True, timeout=120, check=False,
    )  # fmt: skip
    if r.returncode != 0:
        raise UsageError(f"the mock's gripper stage did not compile: {r.stderr.strip()[-500:]}")
    _mkdir(folder)
    os.replace(out, lib)  # atomic: a concurrent mock sees the whole library or none
    shutil.rmtree(work, ignore_errors=True)
    return lib


def _mkdir(path: Path) -> Path:
    path.mkdir(parents=True, exist_ok=True, mode=0o700)
    return path


class MockGripper:
    """The generated gripper stage of ``spec`` (a coordinate of ``model``) at the step ``step`` s, from ``q0``."""

    def __init__(self, model: RobotModel, spec: GripperSpec, step: float, q0: float) -> None:
        self.spec = spec
        lib = ctypes.CDLL(str(_library(model, spec, step)))
        p = _PREFIX
        lib.mg_size.restype = ctypes.c_size_t
        for name in ("mg_applied", "mg_ref", f"{p}_gripper_update"):
            getattr(lib, name).restype = ctypes.c_double
        lib.mg_detected.restype = ctypes.c_int
        getattr(lib, f"{p}_gripper_init").argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        getattr(lib, f"{p}_gripper_update").argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_double]
        getattr(lib, f"{p}_gripper_command").argtypes = [ctypes.c_void_p, *[ctypes.c_double] * 3, ctypes.c_char_p,
                                                          ctypes.c_size_t]  # fmt: skip
        getattr(lib, f"{p}_gripper_check").argtypes = [*[ctypes.c_double] * 3, ctypes.c_char_p, ctypes.c_size_t]
        self._lib = lib
        self._state = ctypes.create_string_buffer(int(lib.mg_size()))
        getattr(lib, f"{p}_gripper_init")(self._state, float(q0), float(step))
        self.opening = float(q0)
        self.rate = 0.0
        self.force = 0.0
        self.detected = False
        self.commands = 0

    def check(self, opening: float, speed: float, force: float) -> str:
        """Why (opening, speed, force) is no valid command, or ""."""
        err = ctypes.create_string_buffer(200)
        rc = getattr(self._lib, f"{_PREFIX}_gripper_check")(float(opening), float(speed), float(force), err, 200)
        return "" if rc == 0 else err.value.decode(errors="replace")

    def command(self, opening: float, speed: float, force: float) -> str:
        """Take a new command (the reference goes on from where it is); "" or why it was refused (unchanged)."""
        err = ctypes.create_string_buffer(200)
        fn = getattr(self._lib, f"{_PREFIX}_gripper_command")
        if fn(self._state, float(opening), float(speed), float(force), err, 200) != 0:
            return err.value.decode(errors="replace")
        self.commands += 1
        return ""

    def update(self, q: float, qd: float) -> float:
        """The finger force (N) of this step at the measured opening q and rate qd."""
        f = float(getattr(self._lib, f"{_PREFIX}_gripper_update")(self._state, float(q), float(qd)))
        self.opening, self.force, self.rate = float(q), f, float(qd)
        self.detected = bool(self._lib.mg_detected(self._state))
        return f

    @property
    def reference(self) -> float:
        return float(self._lib.mg_ref(self._state))

    def take(self, frame: wire.GripperFrame) -> str:
        """Apply a command frame (percent, see the module doc); "" or why it was refused."""
        s = self.spec
        pct = min(max(float(frame.position), 0.0), 100.0)
        opening = s.open - pct / 100.0 * (s.open - s.closed)
        speed = min(float(frame.velocity), 100.0) / 100.0 * s.max_speed
        force = min(float(frame.force), 100.0) / 100.0 * s.max_force
        return self.command(opening, speed, force)

    def feedback(self, frame_id: int) -> wire.GripperFrame:
        """The feedback frame of the last update (percent, see the module doc)."""
        s = self.spec
        stroke = s.open - s.closed
        closing = 1.0 if stroke >= 0 else -1.0
        flags = (wire.GRIP_ST_DETECTED if self.detected else 0) | (wire.GRIP_ST_COMMANDED if self.commands else 0)
        return wire.GripperFrame(
            frame_id & 0xFFFF,
            100.0 * (s.open - self.opening) / stroke,
            100.0 * self.rate / s.max_speed,
            -100.0 * closing * self.force / s.max_force,
            1,
            flags,
        )
