"""The settings that the simulated task, the robot, the eval env and the scripts share, and their checks: one
home each, in a light module (standard library only) that configs import without MuJoCo.

Syringe sizes (mL) the simulation models (``sim.syringe.SYRINGES`` holds their figures), the start of an episode
("open": the paper's Experiment A, the hand open beside a free syringe; "grasped": Experiment B, the fingers
already in contact), and the image sizes every camera may have.
"""

from __future__ import annotations

import numbers

SYRINGE_SIZES_ML: tuple[int, ...] = (20, 30, 50, 60)
START_MODES: tuple[str, ...] = ("open", "grasped")
IMAGE_SIDE_RANGE_PX: tuple[int, int] = (8, 2048)  # below 8 px the tactile dots vanish; 2048: far beyond 480x640
# Friction coefficients a contact setting may take: 0.05 is below PTFE on steel, 2.0 above soft rubber on glass;
# outside that a figure is a typo, not a material.
FRICTION_RANGE: tuple[float, float] = (0.05, 2.0)


def check_choice(name: str, value, allowed) -> None:
    """ValueError naming ``name``, the bad ``value`` and what is allowed, unless ``value`` is one of ``allowed``."""
    if value not in allowed:
        raise ValueError(f"unknown {name} {value!r}; allowed: {list(allowed)}")


def check_sizes(sizes, where: str = " mL") -> None:
    """ValueError naming the sizes (mL) that the simulation does not model, and the allowed ones, unless every
    one of ``sizes`` is modelled and there is at least one; ``where`` follows the bad values in the message."""
    bad = [s for s in sizes if s not in SYRINGE_SIZES_ML]
    if bad or not sizes:
        raise ValueError(f"unknown syringe size(s) {bad or list(sizes)}{where}; allowed: {list(SYRINGE_SIZES_ML)}")


def _is_int(v) -> bool:
    return isinstance(v, numbers.Integral) and not isinstance(v, bool)


def check_image_hw(name: str, hw) -> tuple[int, int]:
    """``hw`` as (height, width) integers in :data:`IMAGE_SIDE_RANGE_PX`, or a ValueError naming ``name`` and the
    value."""
    lo, hi = IMAGE_SIDE_RANGE_PX
    try:
        h, w = hw
    except (TypeError, ValueError):
        h = w = None
    if not (_is_int(h) and _is_int(w) and lo <= h <= hi and lo <= w <= hi):
        raise ValueError(f"{name} must be (height, width) integers in [{lo}, {hi}] pixels, got {hw!r}")
    return int(h), int(w)


def check_friction(name: str, value) -> float:
    """``value`` as a float friction coefficient in :data:`FRICTION_RANGE`, or a ValueError naming ``name``."""
    lo, hi = FRICTION_RANGE
    ok = isinstance(value, numbers.Real) and not isinstance(value, bool) and lo <= float(value) <= hi
    if not ok:
        raise ValueError(f"{name} must be a friction coefficient in [{lo}, {hi}], got {value!r}")
    return float(value)
