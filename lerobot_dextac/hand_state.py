"""What one read of the hand gives: the data types that the simulated and the real backend, the robot, the
teleoperator, the sensor hold and the datasets share (the bottom floor, beside :mod:`.features`).

Units: radians for joints, newtons, millimetres in the fingertip sensor frame (see :mod:`.features`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


@dataclass
class FingertipFrame:
    """One BioTip sensor in one control step."""

    markers_mm: np.ndarray  # (415, 3) current marker cloud P_i(t), sensor frame, NaN where lost
    force_n: float  # eq. (3) scaled to newtons, compressive >= 0
    cop_mm: np.ndarray  # (2,) eq. (4) xy, sensor frame; (0, 0) without a valid CoP (tactile.biotip.cop_is_valid)
    images: dict[str, np.ndarray] = field(default_factory=dict)  # {"left": HxWx3, "right": HxWx3} uint8
    healthy: bool = True  # False when most markers are lost or the cameras stopped delivering


@dataclass
class HandState:
    """Everything one observation needs, read at one instant."""

    joints_rad: np.ndarray  # (11,) GX11 joint order
    fingertips: dict[str, FingertipFrame]  # keyed by finger name (thumb, index, middle)
    fixed_rgb: np.ndarray | None = None  # HxWx3 uint8 of the fixed camera beside the hand
