"""The mock's world log joined with main's log: free-body poses, object joints and contacts on the recording's
time base.

The mock writes a row per stepped command frame (``exsce-hil mock --world-log``, :mod:`exsce.hil.world_dynamics`)
and a row per robot-world contact of each step; main's ``--log`` row ``c`` of a segment holds the state read at
its cycle ``c``, the feedback of frame id ``first_frame_id + c`` (mod 65536; main's JSON line). Each segment's
main numbers its frames from the same initial id again, so :class:`WorldLog` hands out only the rows written
since the last call and a frame id maps to its last step in them (the later segment's).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from exsce.bdd.run.recording import Contact

#: a free body's pose columns: ``objpose:<body>/<x|y|z|qx|qy|qz|qw>`` (the mujoco driver's names)
POSE_PREFIX = "objpose:"
POSE_AXES = ("x", "y", "z", "qx", "qy", "qz", "qw")
#: an object joint's position column: ``obj:<instance>/<joint>``
OBJECT_PREFIX = "obj:"


@dataclass
class _Tail:
    """The complete lines of a growing CSV file not yet handed out."""

    path: Path
    offset: int = 0
    header: list[str] = field(default_factory=list)

    def take(self) -> list[list[str]]:
        try:
            with self.path.open("rb") as f:
                f.seek(self.offset)
                data = f.read()
        except OSError:
            return []
        end = data.rfind(b"\n") + 1  # a line still being written stays for later
        self.offset += end
        lines = data[:end].decode(errors="replace").splitlines()
        if not self.header and lines:
            self.header = lines.pop(0).split(",")
        return [row for line in lines if len(row := line.split(",")) == len(self.header)]


@dataclass
class SegmentWorld:
    """The world of one segment on its main's rows: each free body's pose (rows, 7: position, quaternion
    x y z w; NaN where no step matched), the gripper's state per row, the contacts."""

    poses: dict[str, np.ndarray]
    grip: dict[str, np.ndarray]
    contacts: list[Contact]
    objects: dict[str, np.ndarray] = field(default_factory=dict)  # object joint ``<instance>/<joint>`` -> rows


class WorldLog:
    """The mock's world log at ``path`` (and its ``.contacts.csv``), read as it grows."""

    def __init__(self, path: Path) -> None:
        self.path = Path(path)
        self._poses = _Tail(self.path)
        self._contacts = _Tail(self.path.with_name(self.path.name.removesuffix(".csv") + ".contacts.csv"))

    def segment(self, first_frame_id: int, t: np.ndarray, offset: float) -> SegmentWorld:
        """The rows written since the last call joined with main's rows (times ``t``, s from the segment's
        start; ``offset``: the segment's start on the recording's time base)."""
        rows = self._poses.take()
        contact_rows = self._contacts.take()
        header = self._poses.header
        n = len(t)
        step_of: dict[int, int] = {}  # frame id -> its last step in these rows, and that row
        row_of: dict[int, int] = {}
        for k, row in enumerate(rows):
            fid = int(row[1])
            step_of[fid], row_of[fid] = int(row[0]), k
        wanted = [(first_frame_id + c) & 0xFFFF for c in range(n)]
        index = np.array([row_of.get(fid, -1) for fid in wanted], dtype=int)
        table = np.array([[float(v) for v in row] for row in rows], dtype=float).reshape(len(rows), len(header))
        picked = np.full((n, len(header)), np.nan)
        hit = index >= 0
        if len(rows):
            picked[hit] = table[index[hit]]
        col = {name: i for i, name in enumerate(header)}
        bodies = dict.fromkeys(
            h.removeprefix(POSE_PREFIX).rsplit("/", 1)[0] for h in header if h.startswith(POSE_PREFIX)
        )
        poses = {b: picked[:, [col[f"{POSE_PREFIX}{b}/{a}"] for a in POSE_AXES]] for b in bodies}
        grip: dict[str, np.ndarray] = {
            name: picked[:, col[name]] for name in ("grip_q", "grip_qd", "grip_force", "grip_detected") if name in col
        }
        cycle_of = {fid: c for c, fid in enumerate(wanted)}
        ccol = {name: i for i, name in enumerate(self._contacts.header)}
        contacts = []
        for row in contact_rows:
            fid, step = int(row[ccol["frame_id"]]), int(row[ccol["step"]])
            c = cycle_of.get(fid)
            if c is None or step_of.get(fid) != step:
                continue  # a step main did not log (its start and stop exchanges), or an earlier segment's
            contacts.append(
                Contact(
                    t=offset + float(t[c]),
                    robot_body=row[ccol["robot_body"]],
                    world_body=row[ccol["world_body"]],
                    normal_force=float(row[ccol["normal_force"]]),
                    penetration=float(row[ccol["penetration"]]),
                    world_geom=row[ccol["world_geom"]],
                    point=(float(row[ccol["x"]]), float(row[ccol["y"]]), float(row[ccol["z"]])),
                )
            )
        objects = {h.removeprefix(OBJECT_PREFIX): picked[:, col[h]] for h in header if h.startswith(OBJECT_PREFIX)}
        return SegmentWorld(poses, grip, contacts, objects)
