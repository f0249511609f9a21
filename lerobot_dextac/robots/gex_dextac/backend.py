"""The interface every GX11 hand backend implements (MuJoCo sim, real Dynamixel + BioTip hardware).

``GexDextac`` (the LeRobot robot) talks only to this interface, so datasets, policies and the tactile
controller move between sim and real unchanged. Units: radians for joints, newtons, millimetres in
the fingertip sensor frame (see :mod:`lerobot_dextac.features`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np

from lerobot_dextac.hand_state import FingertipFrame, HandState  # noqa: F401 (the interface's data types)


class HandBackend(Protocol):
    @property
    def is_connected(self) -> bool: ...

    def connect(self) -> None: ...

    def disconnect(self) -> None:
        """Must leave the hand safe: torque off on hardware."""

    def set_teaching(self, teaching: bool) -> None:
        """True: motors backdrivable (torque off / zero gain) so the hand can be moved by a person.
        False: deployment, position servo on."""

    def read_state(self) -> HandState: ...

    def command_joints(self, q_target_rad: np.ndarray) -> None:
        """Send an 11-vector of joint targets (already clipped to the joint limits by the caller)."""

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) radians, GX11 joint order."""
