"""Pinocchio on the Gen3 vendor URDF: the independent referee of the scenario drivers' end frame."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import reference


class PinGen3:
    """Pinocchio's ``end_effector_link`` of the vendor URDF (the embedded Gen3's end frame) and its velocity limits."""

    def __init__(self) -> None:
        pin = pytest.importorskip("pinocchio")
        self.pin = pin
        urdf = reference("kinova_gen3", "GEN3-7DOF-NOVISION_V12_revolute-variant.urdf")
        self.model = pin.buildModelFromUrdf(str(urdf))
        self.data = self.model.createData()
        self.frame = self.model.getFrameId("end_effector_link")
        self.velocity_limit = np.array(self.model.velocityLimit, dtype=float)

    def pose(self, q) -> np.ndarray:
        """The end frame's 4×4 pose wrt the robot's root at ``q``."""
        self.pin.framesForwardKinematics(self.model, self.data, np.asarray(q, dtype=float))
        return self.data.oMf[self.frame].homogeneous.copy()
