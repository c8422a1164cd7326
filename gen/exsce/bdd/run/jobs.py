"""Scenario jobs: one per scenario × target × world variant."""

from __future__ import annotations

import hashlib
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any


def file_digest(path: str | None) -> str:
    """SHA-256 of a file's bytes ("" for None)."""
    if path is None:
        return ""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


@dataclass(frozen=True)
class Job:
    """One scenario to execute on one target (see ``docs/scenarios.md``)."""

    feature: str  # absolute path of the .feature file
    line: int  # line of its "Scenario:" keyword (behave runs feature:LINE)
    scenario: str  # the scenario's name
    target: str  # "sim" | "mujoco" | "kinova_gen3"
    binding: str  # absolute path of the binding file
    world: str | None  # a world file replacing the binding's (a floor-plan variant), or None
    work_dir: str  # a fresh folder for this job's artefacts
    cache_dir: str  # the build cache root shared by all jobs
    port: int = 0  # a free 127.0.0.1 TCP port reserved for this job (kinova_gen3: zenoh)
    timeout_s: float = 600.0  # hard wall-clock limit for the job

    def key(self) -> str:
        """A stable id from the contents (not the paths) of the feature, binding and world, the line and target."""
        h = hashlib.sha256()
        for part in (
            file_digest(self.feature),
            str(self.line),
            self.target,
            file_digest(self.binding),
            file_digest(self.world),
        ):
            h.update(part.encode())
            h.update(b"\0")
        return h.hexdigest()[:16]

    def to_json(self) -> dict[str, Any]:
        return asdict(self)

    @staticmethod
    def from_json(data: dict[str, Any]) -> Job:
        return Job(**data)
