"""Simulated BioTip gel: turns MuJoCo contacts on a fingertip pad into the 415-marker cloud P_i(t).

The pad is a sphere of the dome's radius. MuJoCo gives each contact's normal and force; the gel's
indentation comes from the force through the BioTip's force-indentation curve,
``indentation = GEL_INDENTATION_MM_AT_1N * sqrt(F / 1 N)`` (0.9 mm at 1 N, 1.6 mm at 3 N, 2.0 mm at 5 N,
close to a silicone dome's measured curve), not from MuJoCo's penetration, whose stiffness is scaled by
each finger's effective mass and so differs between fingers. With the square-root curve eq. (3)'s sum,
which grows with the square of the indentation for a sphere, is linear in force, so one gain
(:data:`~lerobot_dextac.tactile.biotip.FORCE_GAIN_N_PER_MM`) converts it to newtons. The object is taken
as locally planar: every marker that lies beyond the plane tangent to the gel at the contact, moved in by
the indentation, is pushed back onto it along the contact normal (the gel conforms to the object). The
indentation field is then spread over neighbouring markers by a Gaussian kernel (sigma 1.5 mm, the
gel's elastic coupling), and friction adds shear: markers near the contact move with the tangential
contact force over the gel's lateral stiffness. Shear follows Coulomb stick/slip: while the contact
sticks the tangential force (and the marker shift) grows with the load; once MuJoCo's friction cone is
reached the contact slips and the shift saturates at mu * f_n / k_shear.

Frames: markers in the sensor frame (mm; origin at the dome centre, +z outward through the apex), as in
:mod:`lerobot_dextac.tactile.biotip`. Contact data in the MuJoCo world frame (m).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_dextac.tactile.biotip import dome_markers

NORMAL_SIGMA_MM = 1.5
SHEAR_SIGMA_MM = 2.5
SHEAR_STIFFNESS_N_PER_MM = 2.0  # lateral gel stiffness: 0.5 mm marker shift per newton of friction
GEL_INDENTATION_MM_AT_1N = 0.9


def indentation_mm(normal_force_n: float) -> float:
    """Gel compression at the contact centre for a normal force (the BioTip curve, see module doc)."""
    return GEL_INDENTATION_MM_AT_1N * float(np.sqrt(max(normal_force_n, 0.0)))


@dataclass
class PadContact:
    """One contact between the pad and an object, world frame (the penetration is MuJoCo's, kept for
    stability checks; the gel's indentation comes from the force)."""

    point_m: np.ndarray  # (3,) MuJoCo contact position (midway between the surfaces)
    normal_into_object: np.ndarray  # (3,) unit, from the pad towards the object
    penetration_m: float  # >= 0
    force_on_pad_n: np.ndarray  # (3,) contact force acting on the pad
    geom: int = -1  # the other geom's id


class GelModel:
    """Marker cloud of one fingertip from its contacts. Precomputes the spreading kernel once."""

    def __init__(self, reference_mm: np.ndarray | None = None):
        self.reference_mm = dome_markers() if reference_mm is None else np.asarray(reference_mm, dtype=np.float64)
        p = self.reference_mm
        d2 = ((p[:, None, :] - p[None, :, :]) ** 2).sum(-1)
        kernel = np.exp(-d2 / (2 * NORMAL_SIGMA_MM**2))
        kernel[kernel < 1e-3] = 0.0
        # Row-normalised: each marker takes the kernel-weighted mean indentation of its neighbours.
        self._spread = kernel / kernel.sum(axis=1, keepdims=True)
        self._normals = p / np.linalg.norm(p, axis=1, keepdims=True)

    def markers(self, contacts: list[PadContact], site_pos_m: np.ndarray, site_rot: np.ndarray) -> np.ndarray:
        """P_i(t), (415, 3) mm, sensor frame, for the given contacts (world frame)."""
        p0 = self.reference_mm
        if not contacts:
            return p0.copy()
        # Marker positions in the world frame, metres.
        world = site_pos_m + (p0 / 1000.0) @ site_rot.T
        depth = np.zeros(len(p0))
        shear_world = np.zeros((len(p0), 3))
        normal_world = np.zeros((len(p0), 3))
        for c in contacts:
            n = c.normal_into_object
            f_n = -(c.force_on_pad_n @ n)
            if f_n <= 0:
                continue
            # Object surface: tangent to the undeformed dome at the contact, moved in by the indentation.
            radius_m = np.linalg.norm(p0[0]) / 1000.0
            surface = site_pos_m + n * (radius_m - indentation_mm(f_n) / 1000.0)
            d = (world - surface) @ n  # how far each marker lies inside the object, m
            inside = d > 0
            if not inside.any():
                continue
            d = np.where(inside, d, 0.0)
            take = d > depth
            depth = np.where(take, d, depth)
            normal_world[take] = n
            tangential = c.force_on_pad_n - n * (c.force_on_pad_n @ n)
            r2 = ((world - c.point_m) ** 2).sum(-1) * 1e6  # mm^2
            w = np.exp(-r2 / (2 * SHEAR_SIGMA_MM**2))
            shear_world += w[:, None] * tangential[None, :] / SHEAR_STIFFNESS_N_PER_MM  # mm
        if not depth.any():
            return p0.copy()
        depth_mm = self._spread @ (depth * 1000.0)
        # The gel is pushed back along the contact normal; where the spread reaches markers that were
        # not touched, they move along the local inward dome normal instead.
        normal_sensor = normal_world @ site_rot
        untouched = ~normal_world.any(axis=1)
        normal_sensor[untouched] = self._normals[untouched]
        delta_sensor = -depth_mm[:, None] * normal_sensor + shear_world @ site_rot
        return p0 + delta_sensor
