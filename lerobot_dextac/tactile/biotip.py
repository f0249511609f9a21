"""GelStereo BioTip fingertip: marker layout and the DexTac tactile equations (1)-(4).

Shared by the simulated gel (:mod:`.gel_model`) and the real stereo pipeline (:mod:`.stereo`), so
both turn a marker cloud into force and centre of pressure the same way.

Sensor frame (all marker coordinates): millimetres, origin at the centre of the dome's sphere,
+z the outward normal through the apex, x and y span the tangent plane at the apex (x is the
fingertip link's x axis, so for every finger +x points to the finger's nail side when it flexes).
The gel is a spherical cap of radius :data:`DOME_RADIUS_MM` with :data:`N_MARKERS` markers on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_dextac.features import N_MARKERS  # noqa: F401 (415 markers: part of the dataset contract)

DOME_RADIUS_MM = 10.0
# Half-angle of the gel cap, measured from +z: the markers cover the apex and the pad-side flanks.
DOME_HALF_ANGLE_DEG = 80.0
# Press threshold delta of eq. (2), mm of marker displacement.
PRESS_THRESHOLD_MM = 0.05
# Force gain: newtons per mm of summed z-displacement of pressed markers (eq. 3): 1 N gives a sum of
# about 19.5 mm on the simulated gel at 1-5 N (within 3%). Identified in the
# simulator by pressing a flat plate onto the pad at known forces (tests/tactile/test_gel_model.py
# checks it); a real sensor has its own value in its calibration file.
FORCE_GAIN_N_PER_MM = 0.0514
# Contact gate. Eq. (4) with the press threshold alone moves the CoP onto a single marker that the
# tracker's noise pushed past delta: a one-frame CoP spike of up to the dome's 9.8 mm radius at 0 N.
# A fingertip is in contact only when at least MIN_CONTACT_MARKERS markers are pressed; otherwise
# eqs. (3)-(4) read no contact (F = 0 N, no CoP). Estimate, from the simulated BioTip: at 0.01 mm of
# noise per axis one frame in about 140 has one noise-pressed marker (two in the same frame: about one
# in 40,000; three: about one in 10^8), while the lightest press the gel resolves (0.05 N on a flat plate)
# already presses 5 markers. A real sensor with more tracker noise than that needs a larger value:
# read_markers takes it as an argument, and both backends pass this default today.
MIN_CONTACT_MARKERS = 3
# The CoP is valid only above this force: below it, the pressed markers' mean is dominated by which few
# markers crossed delta. Estimate: 0.05 N on the simulated gel reads 0.015 N and its CoP is within 0.3 mm of
# the press; one noise-pressed marker adds at most about 0.003 N (0.05 mm x the gain).
COP_MIN_FORCE_N = 0.01
# What an invalid CoP is stored as (sensor frame, mm): the dome apex, the rest CoP of eq. (4) over all markers.
NO_CONTACT_COP_MM = (0.0, 0.0)


def dome_markers(
    n: int = N_MARKERS, radius_mm: float = DOME_RADIUS_MM, half_angle_deg: float = DOME_HALF_ANGLE_DEG
) -> np.ndarray:
    """Reference marker positions P_i(0), shape (n, 3), mm, sensor frame.

    A Fibonacci spiral on the cap gives near-uniform spacing (about 0.8 mm for the defaults); the
    order is fixed (marker 0 at the apex, then outwards), so index i names the same marker in the sim,
    the real tracker and every dataset.
    """
    cos_max = np.cos(np.radians(half_angle_deg))
    i = np.arange(n, dtype=np.float64)
    # Equal-area rings in z between 1 and cos_max.
    z = 1.0 - (1.0 - cos_max) * (i + 0.5) / n
    z[0] = 1.0
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, None))
    phi = i * np.pi * (3.0 - np.sqrt(5.0))
    return np.stack([r * np.cos(phi), r * np.sin(phi), z], axis=1) * radius_mm


@dataclass(frozen=True)
class TactileReading:
    """What one sensor reports in one frame."""

    force_n: float  # compressive normal force, N (>= 0 when pressed)
    displacement_sum_mm: float  # eq. (3) as written: sum of dP_z over pressed markers (<= 0 when pressed)
    cop_mm: np.ndarray  # (2,) eq. (4), xy of the centre of pressure, mm, sensor frame; NO_CONTACT_COP_MM if invalid
    n_pressed: int  # markers counted by eqs. (3)-(4): 0 below the contact gate
    n_valid: int
    cop_valid: bool  # the CoP means something (see cop_is_valid); False: cop_mm is NO_CONTACT_COP_MM


def displacement(markers_mm: np.ndarray, reference_mm: np.ndarray) -> np.ndarray:
    """Eq. (1): dP_i(t) = P_i(t) - P_i(0). Shapes (..., n, 3)."""
    return np.asarray(markers_mm) - np.asarray(reference_mm)


def pressed_mask(delta_mm: np.ndarray, threshold_mm: float = PRESS_THRESHOLD_MM) -> np.ndarray:
    """Eq. (2): y_i = 1 where |dP_i| > delta. Lost markers (NaN) are never pressed."""
    norm = np.linalg.norm(delta_mm, axis=-1)
    return np.nan_to_num(norm, nan=0.0) > threshold_mm


def displacement_sum(delta_mm: np.ndarray, pressed: np.ndarray) -> np.ndarray:
    """Eq. (3): f_z = sum_i dP_i,z * y_i, in mm (negative under compression: z points outward)."""
    dz = np.nan_to_num(delta_mm[..., 2], nan=0.0)
    return (dz * pressed).sum(axis=-1)


def center_of_pressure(markers_mm: np.ndarray, pressed: np.ndarray, valid: np.ndarray | None = None) -> np.ndarray:
    """Eq. (4), xy only: mean of the pressed markers' current positions, or of all markers when none
    is pressed. ``valid`` masks lost markers out of both means. Returns (..., 2) mm."""
    xy = np.asarray(markers_mm)[..., :2]
    if valid is None:
        valid = np.isfinite(xy).all(axis=-1)
    xy = np.where(valid[..., None], xy, 0.0)
    y = (pressed & valid).astype(np.float64)
    n_pressed = y.sum(axis=-1, keepdims=True)
    weights = np.where(n_pressed > 0, y, valid.astype(np.float64))
    total = np.maximum(weights.sum(axis=-1, keepdims=True), 1.0)
    return (xy * weights[..., None]).sum(axis=-2) / total


def cop_is_valid(force_n, min_force_n: float = COP_MIN_FORCE_N):
    """Whether a reading's CoP means something: its force (after the contact gate, so 0 N without contact)
    is at least ``min_force_n``. The one rule for the sensor, the datasets' validity flags, the policy's CoP
    loss and eq. (10) of the controller. Works on arrays (NaN: not valid)."""
    return np.nan_to_num(np.asarray(force_n, dtype=np.float64), nan=-np.inf) >= min_force_n


def read_markers(
    markers_mm: np.ndarray,
    reference_mm: np.ndarray,
    threshold_mm: float = PRESS_THRESHOLD_MM,
    force_gain_n_per_mm: float = FORCE_GAIN_N_PER_MM,
    min_contact_markers: int = MIN_CONTACT_MARKERS,
    cop_min_force_n: float = COP_MIN_FORCE_N,
) -> TactileReading:
    """Eqs. (1)-(4) for one sensor behind the contact gate: marker cloud (415, 3) mm -> force (N) and CoP
    (mm). Fewer than ``min_contact_markers`` pressed markers read as no contact (0 N); the CoP is
    :data:`NO_CONTACT_COP_MM` unless the force reaches ``cop_min_force_n``."""
    markers_mm = np.asarray(markers_mm, dtype=np.float64)
    valid = np.isfinite(markers_mm).all(axis=-1)
    delta = displacement(markers_mm, reference_mm)
    pressed = pressed_mask(delta, threshold_mm) & valid
    if pressed.sum() < min_contact_markers:
        pressed = np.zeros_like(pressed)
    fz = float(displacement_sum(delta, pressed))
    force_n = -force_gain_n_per_mm * fz + 0.0  # + 0.0: no -0.0 without contact
    cop_valid = bool(cop_is_valid(force_n, cop_min_force_n))
    cop = center_of_pressure(markers_mm, pressed, valid) if cop_valid else np.array(NO_CONTACT_COP_MM, np.float64)
    return TactileReading(
        force_n=force_n,
        displacement_sum_mm=fz,
        cop_mm=cop,
        n_pressed=int(pressed.sum()),
        n_valid=int(valid.sum()),
        cop_valid=cop_valid,
    )
