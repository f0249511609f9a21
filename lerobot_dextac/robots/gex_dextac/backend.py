"""The interface every GX11 hand backend implements (MuJoCo sim, real Dynamixel + BioTip hardware).

``GexDextac`` (the LeRobot robot) talks only to this interface, so datasets, policies and the tactile
controller move between sim and real unchanged. Units: radians for joints, newtons, millimetres in
the fingertip sensor frame (see :mod:`lerobot_dextac.features`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass
class FingertipFrame:
    """One BioTip sensor in one control step."""

    markers_mm: np.ndarray  # (415, 3) current marker cloud P_i(t), sensor frame, NaN where lost
    force_n: float  # eq. (3) scaled to newtons, compressive >= 0
    cop_mm: np.ndarray  # (2,) eq. (4) xy, sensor frame
    images: dict[str, np.ndarray] = field(default_factory=dict)  # {"left": HxWx3, "right": HxWx3} uint8
    healthy: bool = True  # False when most markers are lost or the cameras stopped delivering

    @property
    def cop_valid(self) -> bool:
        """Whether ``cop_mm`` is a measured contact location (tactile.biotip.cop_is_valid on the force)."""
        from lerobot_dextac.tactile.biotip import cop_is_valid

        return bool(cop_is_valid(self.force_n))


@dataclass
class HandState:
    """Everything one observation needs, read at one instant."""

    joints_rad: np.ndarray  # (11,) GX11 joint order
    fingertips: dict[str, FingertipFrame]  # keyed by finger name (thumb, index, middle)
    fixed_rgb: np.ndarray | None = None  # HxWx3 uint8 of the fixed camera beside the hand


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
