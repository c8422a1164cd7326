"""The mock Gen3's physics in an exsce-env world: MuJoCo simulates the world's MJCF (``--world``).

:func:`load_mock_world` reads a world file for the mock: its robot must be the embedded Gen3 (the
arm the mock stands for, alone or with a parallel-jaw gripper; another tool or robot is refused, exit 2
naming the world file), and
MuJoCo must compile the world's MJCF (:func:`exsce.env.world.export_mjcf.world_mjcf_files`: the
mount, the floor plan's walls and floors, objects, doors, free bodies).

:class:`WorldDynamics` has :class:`exsce.hil.mock.ArmDynamics`'s ``step`` interface, on the
compiled world; the robot's joints are found by name as the mujoco target does
(targets/mujoco/robif_mujoco.c.j2), their ``qpos`` is exsce's q (the MJCF builds the arm at the
world's q0 with ``ref`` = q0, so MuJoCo's qpos0 = that q0 and no offset applies). Per step:

* the commanded torques go to ``qfrc_applied`` of the robot's dofs, ``mj_step`` with the timestep
  = the mock's dt (one control period per command frame, lock-step as before);
* locked joints (actuator not in torque mode, faulted or told to ignore the command) are held by a
  joint equality (``<equality><joint joint1=…>`` at the position where the lock began, toggled with
  ``eq_active``; MuJoCo's joint equality is relative to ``qpos0``, so its ``polycoef[0]`` is q - qpos0),
  which gives the other joints the constrained dynamics; after the step their qpos is restored and their
  qvel zeroed, so a locked joint does not creep through the soft constraint;
* gravity-compensated actuators (``gravity=False``) add MuJoCo's own gravity torques of the robot's
  dofs (``qfrc_bias`` from ``mj_rne`` at zero velocity, at the step's q), whatever the mount's
  orientation; contact and joint-limit forces are MuJoCo's, the world's other bodies move freely.

With a gripper the arm's joints are the 7 the bridge drives; the master finger is driven by the generated
gripper stage (:class:`exsce.hil.mock_gripper.MockGripper`, the mock's gripper channel): its force goes to
the MJCF actuator ``exsce_gripper`` when the world's MJCF has it (ctrl = the finger force, N), else to
``qfrc_applied`` of the master finger's dof; the mimic finger follows through the MJCF's equality. Without
a command it holds the opening of the world's q0.

:meth:`WorldDynamics.open_log` (``exsce-hil mock --world-log PATH``) writes one CSV row per stepped command
frame (``step``, ``frame_id``, MuJoCo's ``time``, the gripper's ``grip_q``, ``grip_qd``, ``grip_force``,
``grip_detected``, then each free body's pose ``objpose:<body>/<x|y|z|qx|qy|qz|qw>``, quaternion x y z w,
then each object joint's position ``obj:<instance>/<joint>``, doors and drawers)
and, in ``PATH`` with ``.contacts.csv`` for ``.csv``, one row per robot-world contact of that step (``step``,
``frame_id``, ``robot_body``, ``world_body``, ``world_geom``, ``normal_force``, ``penetration``, ``x``, ``y``,
``z``): what the scenario runner's gen3 driver joins with main's log by frame id.

The world advances also while every robot joint is locked (``world_steps = True``): doors swing and
objects fall whatever the arm's modes. :meth:`WorldDynamics.world_state` is what the mock's state query
adds: free bodies (position, quaternion w x y z), object joints (position), the robot's current contacts.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from exsce.errors import ExsceError, Problem, UsageError

#: joint equalities that hold a locked robot joint: their names are ``<prefix><joint name>``
HOLD_PREFIX = "exsce-mock-hold/"


@dataclass
class MockWorld:
    """A world the mock simulates: the file, its MJCF (with the hold equalities) and assets, the robot's q0."""

    file: str
    mjcf: str
    assets: dict[str, bytes]
    joint_names: list[str]
    q0: list[float]
    gripper: Any = None  # GripperSpec of a mounted parallel-jaw gripper, or None
    model: Any = None  # the world's robot model (arm + tool)
    gripper_q0: float = 0.0  # the gripper coordinate's initial opening, m


#: the MJCF actuator that drives the gripper's master finger (ctrl = its force, N), when the export has it
GRIPPER_ACTUATOR = "exsce_gripper"


def load_mock_world(path: Path | str) -> MockWorld:
    """Read ``path`` for the mock; :class:`UsageError` (``file: robot: problem``) if the mock cannot simulate it."""
    from exsce.env.world import load_world
    from exsce.env.world.export_mjcf import world_mjcf_files
    from exsce.env.world.robot_entry import embedded_robot, is_embedded
    from exsce.env.world.world import refusal_error

    p = Path(path)
    if not p.is_file():
        raise UsageError([Problem(str(path), "", "no such world file")])
    world = load_world(p)
    entry = world.robot_entry
    mounted = entry.mounted if entry is not None else None
    gripper = entry.gripper if entry is not None else None
    arm_names = [j.name for j in embedded_robot().movable_joints()]
    names = [j.name for j in world.robot.movable_joints()]
    with_gripper = (
        entry is not None
        and mounted is not None
        and gripper is not None
        and not entry.files
        and names == [*arm_names, gripper.joint]
    )
    if not with_gripper and (mounted is not None or not is_embedded(world.robot)):
        what = "a tool mounted on it" if mounted is not None else f"the robot '{world.robot.name}'"
        raise UsageError(
            [
                Problem(
                    world.file,
                    "robot",
                    "the mock simulates the embedded Kinova Gen3, alone or with a parallel-jaw gripper; "
                    f"this world has {what} (run it on the sim or mujoco target)",
                )
            ]
        )
    try:
        files = world_mjcf_files(world)
    except ExsceError as exc:
        raise refusal_error(world, exc) from None
    q0 = list(world.robot_q0)
    return MockWorld(
        world.file,
        _with_holds(files.text, arm_names),
        dict(files.assets),
        arm_names,
        q0[:7],
        gripper if with_gripper else None,
        world.robot,
        float(q0[7]) if with_gripper else 0.0,
    )


def _with_holds(text: str, joints: Sequence[str]) -> str:
    """The MJCF with one inactive joint equality per robot joint (the lock of :class:`WorldDynamics`)."""
    root = ET.fromstring(text)
    eq = root.find("equality")
    if eq is None:
        eq = ET.SubElement(root, "equality")
    for name in joints:
        ET.SubElement(  # relative to qpos0 = the world's q0 (the MJCF's ref): 0 holds the joint at q0
            eq, "joint", {"name": HOLD_PREFIX + name, "joint1": name, "polycoef": "0 0 0 0 0", "active": "false"}
        )
    return ET.tostring(root, encoding="unicode")


class WorldDynamics:
    """MuJoCo on a :class:`MockWorld`, with :class:`exsce.hil.mock.ArmDynamics`'s ``step`` (module docstring)."""

    #: the world moves even while every robot joint is locked (the mock steps it on every frame)
    world_steps = True

    def __init__(self, world: MockWorld, dt: float) -> None:
        import mujoco

        from exsce.env.world.mjcf_compile import compile_mjcf

        self.mj = mujoco
        self.world = world
        self.m = compile_mjcf(world.mjcf, world.assets, file=world.file)
        self.m.opt.timestep = float(dt)
        self.d = mujoco.MjData(self.m)
        self.n = len(world.joint_names)
        ids = [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_JOINT, name) for name in world.joint_names]
        if min(ids) < 0:
            missing = [n for n, i in zip(world.joint_names, ids, strict=True) if i < 0]
            raise UsageError([Problem(world.file, "robot", f"no joint {', '.join(missing)} in the world's MJCF")])
        self.qadr = np.array([self.m.jnt_qposadr[i] for i in ids])
        self.dadr = np.array([self.m.jnt_dofadr[i] for i in ids])
        self.eq = np.array(
            [mujoco.mj_name2id(self.m, mujoco.mjtObj.mjOBJ_EQUALITY, HOLD_PREFIX + n) for n in world.joint_names]
        )
        robot_bodies = self._robot_bodies(ids)
        self.robot_body = np.zeros(self.m.nbody, dtype=bool)
        self.robot_body[list(robot_bodies)] = True
        types = [int(t) for t in self.m.jnt_type]
        self.free = [j for j in range(self.m.njnt) if types[j] == int(mujoco.mjtJoint.mjJNT_FREE)]
        self.objects = [
            j
            for j in range(self.m.njnt)
            if types[j] in (int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE))
            and not self.robot_body[self.m.jnt_bodyid[j]]
        ]
        self._held = np.zeros(self.n, dtype=bool)
        self.contact_steps = 0  # steps that ended with a robot-world contact
        self.max_contact_force = 0.0  # N, the largest normal force of one robot-world contact
        self.qd_zero = np.zeros(self.m.nv)
        self.gripper: Any = None
        self._log: Any = None
        self._contact_log: Any = None
        self._log_rows = 0
        if world.gripper is not None:
            self._init_gripper(world, float(dt))
        mujoco.mj_forward(self.m, self.d)

    def _init_gripper(self, world: MockWorld, dt: float) -> None:
        from exsce.hil.mock_gripper import MockGripper

        mj, m = self.mj, self.m
        j = mj.mj_name2id(m, mj.mjtObj.mjOBJ_JOINT, world.gripper.joint)
        if j < 0:
            raise UsageError([Problem(world.file, "robot", f"no joint {world.gripper.joint} in the world's MJCF")])
        self.grip_qadr, self.grip_dadr = int(m.jnt_qposadr[j]), int(m.jnt_dofadr[j])
        self.grip_actuator = mj.mj_name2id(m, mj.mjtObj.mjOBJ_ACTUATOR, GRIPPER_ACTUATOR)
        self.gripper = MockGripper(world.model, world.gripper, dt, float(self.d.qpos[self.grip_qadr]))

    def _gripper_force(self) -> None:
        """The gripper stage's force of this step on the master finger (actuator ctrl, else qfrc_applied)."""
        d = self.d
        force = self.gripper.update(float(d.qpos[self.grip_qadr]), float(d.qvel[self.grip_dadr]))
        if self.grip_actuator >= 0:
            d.ctrl[self.grip_actuator] = force
        else:
            d.qfrc_applied[self.grip_dadr] += force

    def gripper_state(self) -> dict[str, object] | None:
        """The gripper's feedback (opening m, force N, object detected) and its reference, or None."""
        g = self.gripper
        if g is None:
            return None
        return {"opening": g.opening, "force": g.force, "detected": g.detected, "reference": g.reference,
                "commands": g.commands}  # fmt: skip

    def _robot_bodies(self, ids: list[int]) -> set[int]:
        """The bodies the robot's joints move and all below them, plus the base the first one hangs from."""
        m = self.m
        moved = {int(m.jnt_bodyid[i]) for i in ids}
        bodies = set(moved) | {int(m.body_parentid[min(moved)])}
        for b in range(m.nbody):  # parents precede children
            if int(m.body_parentid[b]) in bodies and b not in bodies and m.body_parentid[b] != 0:
                bodies.add(b)
        bodies.discard(0)
        return bodies

    def _name(self, kind: Any, i: int) -> str:
        return self.mj.mj_id2name(self.m, kind, i) or f"#{i}"

    def _gravity(self) -> np.ndarray:
        """MuJoCo's gravity torques of the robot's dofs at the current qpos (bias at zero velocity)."""
        mj, m, d = self.mj, self.m, self.d
        qvel = d.qvel.copy()
        d.qvel[:] = 0.0
        mj.mj_kinematics(m, d)
        mj.mj_comPos(m, d)
        mj.mj_comVel(m, d)
        bias = np.zeros(m.nv)
        mj.mj_rne(m, d, 0, bias)
        d.qvel[:] = qvel
        return bias[self.dadr]

    def step(
        self,
        q: np.ndarray,
        qd: np.ndarray,
        tau: np.ndarray,
        dt: float,
        locked: np.ndarray | None = None,
        gravity: bool = True,
    ) -> tuple[np.ndarray, np.ndarray]:
        """One MuJoCo step of the world from the robot state (q, qd) under ``tau``; locked joints stay put."""
        m, d = self.m, self.d
        if abs(m.opt.timestep - dt) > 1e-15:
            m.opt.timestep = float(dt)
        held = np.zeros(self.n, dtype=bool) if locked is None else np.asarray(locked, dtype=bool)
        q = np.asarray(q, dtype=float)
        d.qpos[self.qadr] = q
        d.qvel[self.dadr] = np.where(held, 0.0, np.asarray(qd, dtype=float))
        for k in np.flatnonzero(held & ~self._held):  # a lock begins: hold the joint where it is
            # MuJoCo's joint equality holds q - qpos0 = polycoef[0] (positions relative to the reference)
            m.eq_data[self.eq[k], 0] = q[k] - m.qpos0[self.qadr[k]]
        d.eq_active[self.eq] = held
        self._held = held.copy()
        applied = np.where(held, 0.0, np.asarray(tau, dtype=float))
        if not gravity:
            applied = applied + np.where(held, 0.0, self._gravity())
        d.qfrc_applied[:] = 0.0
        d.qfrc_applied[self.dadr] = applied
        if self.gripper is not None:
            self._gripper_force()
        self.mj.mj_step(m, d)
        d.qpos[self.qadr[held]] = q[held]
        d.qvel[self.dadr[held]] = 0.0
        q_new, qd_new = d.qpos[self.qadr].copy(), d.qvel[self.dadr].copy()
        if not (np.all(np.isfinite(d.qpos)) and np.all(np.isfinite(d.qvel))):
            raise FloatingPointError(f"{self.world.file}: MuJoCo's state is no longer finite")
        self._count_contacts()
        return q_new, qd_new

    def open_log(self, path: str | Path) -> None:
        """Start the per-step world log at ``path`` and its contact log (module docstring)."""
        mj, m = self.mj, self.m
        p = Path(path)
        contacts = p.with_name(p.name.removesuffix(".csv") + ".contacts.csv")
        self._log = open(p, "w", buffering=1 << 16)  # noqa: SIM115 - closed by close_log
        self._contact_log = open(contacts, "w", buffering=1 << 16)  # noqa: SIM115
        bodies = [self._name(mj.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j])) for j in self.free]
        cols = ["step", "frame_id", "time", "grip_q", "grip_qd", "grip_force", "grip_detected"]
        cols += [f"objpose:{b}/{a}" for b in bodies for a in ("x", "y", "z", "qx", "qy", "qz", "qw")]
        cols += [f"obj:{self._name(mj.mjtObj.mjOBJ_JOINT, j)}" for j in self.objects]
        self._log.write(",".join(cols) + "\n")
        self._contact_log.write("step,frame_id,robot_body,world_body,world_geom,normal_force,penetration,x,y,z\n")

    def log_step(self, step: int, frame_id: int) -> None:
        """One row of the world log for the step just taken (no-op without a log)."""
        if self._log is None:
            return
        mj, m, d = self.mj, self.m, self.d
        g = self.gripper
        vals = [str(step), str(frame_id), repr(float(d.time))]
        if g is not None:
            vals += [repr(g.opening), repr(g.rate), repr(g.force), "1" if g.detected else "0"]
        else:
            vals += ["nan", "nan", "nan", "0"]
        for j in self.free:
            a = int(m.jnt_qposadr[j])
            w, x, y, z = (float(v) for v in d.qpos[a + 3 : a + 7])
            vals += [repr(float(v)) for v in d.qpos[a : a + 3]] + [repr(x), repr(y), repr(z), repr(w)]
        vals += [repr(float(d.qpos[m.jnt_qposadr[j]])) for j in self.objects]
        self._log.write(",".join(vals) + "\n")
        for rg, wg, force, i in self._robot_contacts():
            c = d.contact[i]
            row = [
                str(step),
                str(frame_id),
                self._name(mj.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[rg])),
                self._name(mj.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[wg])),
                self._name(mj.mjtObj.mjOBJ_GEOM, wg),
                repr(force),
                repr(float(-c.dist)),
                *(repr(float(v)) for v in c.pos),
            ]
            self._contact_log.write(",".join(row) + "\n")
        self._log_rows += 1

    def flush_log(self) -> None:
        if self._log is not None:
            self._log.flush()
            self._contact_log.flush()

    def close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._contact_log.close()
            self._log = self._contact_log = None

    def _robot_contacts(self) -> list[tuple[int, int, float, int]]:
        """(robot geom, world geom, normal force N, contact index) of every current robot-world contact."""
        m, d = self.m, self.d
        out = []
        f = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            r1, r2 = self.robot_body[m.geom_bodyid[g1]], self.robot_body[m.geom_bodyid[g2]]
            if r1 == r2:
                continue
            self.mj.mj_contactForce(m, d, i, f)
            out.append((g1, g2, float(f[0]), i) if r1 else (g2, g1, float(f[0]), i))
        return out

    def _count_contacts(self) -> None:
        contacts = self._robot_contacts()
        if contacts:
            self.contact_steps += 1
            self.max_contact_force = max(self.max_contact_force, max(c[2] for c in contacts))

    def world_state(self) -> dict[str, object]:
        """The world's state for the mock's state query: free bodies, object joints, the robot's contacts."""
        mj, m, d = self.mj, self.m, self.d
        free = []
        for j in self.free:
            a = int(m.jnt_qposadr[j])
            body = self._name(mj.mjtObj.mjOBJ_BODY, int(m.jnt_bodyid[j]))
            free.append(
                {
                    "name": body,
                    "pos": [float(v) for v in d.qpos[a : a + 3]],
                    "quat": [float(v) for v in d.qpos[a + 3 : a + 7]],
                }
            )
        objects = {self._name(mj.mjtObj.mjOBJ_JOINT, j): float(d.qpos[m.jnt_qposadr[j]]) for j in self.objects}
        contacts = [
            {
                "robot_body": self._name(mj.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])),
                "world_body": self._name(mj.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[w])),
                "world_geom": self._name(mj.mjtObj.mjOBJ_GEOM, w),
                "normal_force": f,
            }
            for g, w, f, _ in self._robot_contacts()
        ]
        return {
            "file": self.world.file,
            "time": float(d.time),
            "free_bodies": free,
            "object_joints": objects,
            "contacts": contacts,
            "contact_steps": self.contact_steps,
            "max_contact_force": self.max_contact_force if math.isfinite(self.max_contact_force) else None,
            **({"gripper": self.gripper_state()} if self.gripper is not None else {}),
        }
