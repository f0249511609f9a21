"""The BioTip in rerun: one fingertip's marker cloud coloured by displacement, and its centre of pressure.

Shared by ``lerobot-dextac-viz`` (recorded datasets) and the robot's live display during
``lerobot-record --display_data=true``. Entities, under ``prefix``: ``<finger>/markers`` (Points3D, mm,
sensor frame; lost markers not drawn) and ``<finger>/cop`` (a point on the dome apex plane, its radius
growing with the force, labelled in N).
"""

from __future__ import annotations

import numpy as np

DISP_FULL_SCALE_MM = 1.0  # displacement shown fully red


def displacement_colors(disp_mm: np.ndarray, full_scale_mm: float = DISP_FULL_SCALE_MM) -> np.ndarray:
    """(N,) displacement magnitudes (mm) -> (N, 3) uint8 colours, blue (0) to red (>= full scale);
    lost markers (NaN) grey."""
    s = np.clip(np.nan_to_num(disp_mm, nan=0.0) / full_scale_mm, 0.0, 1.0)
    rgb = np.stack([255 * s, 60 + 80 * (1 - np.abs(2 * s - 1)), 255 * (1 - s)], axis=1).astype(np.uint8)
    rgb[~np.isfinite(disp_mm)] = (128, 128, 128)
    return rgb


def log_fingertip(prefix: str, finger: str, cloud_mm: np.ndarray, reference_mm: np.ndarray, force_n: float,
                  cop_mm, recording=None) -> None:
    """Log one fingertip (cloud (415, 3) mm with NaN where lost) to the active rerun recording."""
    import rerun as rr

    from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM

    cloud = np.asarray(cloud_mm, dtype=np.float64)
    found = np.isfinite(cloud).all(axis=1)
    disp = np.linalg.norm(cloud[found] - np.asarray(reference_mm)[found], axis=1)
    base = f"{prefix}/{finger}" if prefix else finger
    rr.log(
        f"{base}/markers", rr.Points3D(cloud[found], colors=displacement_colors(disp), radii=0.12), recording=recording
    )
    # Dark orange: the force label takes the point's colour, and yellow was unreadable on the web viewer's
    # light background (seen in its screenshot).
    rr.log(
        f"{base}/cop",
        rr.Points3D(
            [[float(cop_mm[0]), float(cop_mm[1]), DOME_RADIUS_MM]],
            colors=[(210, 100, 0)],
            radii=0.2 + 0.1 * max(float(force_n), 0.0),
            labels=[f"{float(force_n):.2f} N"],
        ),
        recording=recording,
    )
