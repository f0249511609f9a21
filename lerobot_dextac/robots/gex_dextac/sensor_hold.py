"""Riding out a short sensor dropout: repeat the last good BioTip / fixed-camera frame for a few frames.

A stereo camera that misses one frame, or a BioTip whose markers are briefly occluded, must not end a
recording or stop the hand: for up to ``max_frames`` consecutive bad frames per sensor the last good
frame is repeated (the controller then keeps its last force reading instead of seeing 0 N, which would
make eq. (9) press deeper); one more bad frame is a :class:`SensorFault` naming the sensor and why.
The backend has its own, separate limit for a camera that delivers nothing (``max_missed_frames``).
"""

from __future__ import annotations

import logging

import numpy as np

from lerobot_dextac.features import FINGERS, STEREO_SIDES
from lerobot_dextac.hand_state import FingertipFrame, HandState

logger = logging.getLogger(__name__)

FIXED = "fixed camera"


def fingertip_problem(tip: FingertipFrame | None, image_shape: tuple[int, ...] | None) -> str | None:
    """Why this frame cannot be used (None: it can). ``image_shape`` None: images are not checked."""
    if tip is None:
        return "no reading"
    if not tip.healthy:
        return "reported unhealthy (lost markers or camera stopped)"
    if not (np.isfinite(tip.force_n) and np.all(np.isfinite(tip.cop_mm))):
        return f"non-finite force/CoP ({tip.force_n}, {tip.cop_mm})"
    if image_shape is not None:
        for side in STEREO_SIDES:
            img = tip.images.get(side)
            if img is None or tuple(img.shape) != tuple(image_shape):
                return f"tactile image {side!r} missing or of shape {None if img is None else img.shape}"
    return None


class SensorHold:
    """Per-sensor count of consecutive bad frames and the last good frame (one per reader: robot, teleop)."""

    def __init__(self, max_frames: int, fault: type[Exception]):
        self.max_frames = int(max_frames)
        self.fault = fault
        self._good: dict[str, object] = {}
        self._bad: dict[str, int] = {}

    def _use(self, name: str, value, problem: str | None, what: str):
        if problem is None:
            self._good[name] = value
            self._bad[name] = 0
            return value
        n = self._bad.get(name, 0) + 1
        self._bad[name] = n
        if name not in self._good or n > self.max_frames:
            held = "no good frame yet" if name not in self._good else f"{n} frames in a row (limit {self.max_frames})"
            raise self.fault(f"{what} failed: {problem} ({held})")
        logger.warning("%s: %s; repeating its last good frame (%d of %d)", what, problem, n, self.max_frames)
        return self._good[name]

    def apply(self, state: HandState, tactile_shape: tuple[int, ...] | None = None,
              fixed_shape: tuple[int, ...] | None = None, check_fixed: bool = False) -> HandState:
        """The state with each bad fingertip (and, with ``check_fixed``, a bad fixed image) replaced by
        its last good frame; raises ``fault`` past the limit."""
        tips = {}
        for f in FINGERS:
            tip = state.fingertips.get(f)
            tips[f] = self._use(f, tip, fingertip_problem(tip, tactile_shape), f"BioTip sensor on the {f} fingertip")
        fixed = state.fixed_rgb
        if check_fixed:
            bad = fixed is None or tuple(fixed.shape) != tuple(fixed_shape)
            problem = f"delivered {None if fixed is None else fixed.shape}, expected {fixed_shape}" if bad else None
            fixed = self._use(FIXED, fixed, problem, FIXED)
        return HandState(joints_rad=state.joints_rad, fingertips=tips, fixed_rgb=fixed)
