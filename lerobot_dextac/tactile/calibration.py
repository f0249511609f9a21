"""Checkerboard stereo calibration of one BioTip camera pair (OpenCV), used by
``lerobot-dextac-calibrate-biotip``.

Intrinsics per camera (``cv2.calibrateCamera``), then the right camera relative to the left one
(``cv2.stereoCalibrate``, intrinsics refined jointly). The sensor frame of :mod:`.biotip` cannot be
seen by a checkerboard; it is placed from the mechanical design: x along the baseline (left ->
right optical centre), z along the mean optical axis, the midpoint of the optical centres at
``camera_z_mm`` on the z axis (the dome sphere's centre is the origin). Units: mm, px.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from lerobot_dextac.tactile.biotip import FORCE_GAIN_N_PER_MM
from lerobot_dextac.tactile.stereo import StereoCalibration
from lerobot_dextac.tactile.synthetic import checkerboard_points

MIN_VIEWS = 6


@dataclass
class CalibrationReport:
    n_views: int  # stereo pairs with the board found in both images
    n_rejected: int  # pairs where the board was missing in one image
    rms_left_px: float
    rms_right_px: float
    rms_stereo_px: float  # what cv2.stereoCalibrate reports: RMS reprojection error over both cameras
    baseline_mm: float
    per_view_rms_px: list[float] = field(default_factory=list)

    def lines(self) -> list[str]:
        return [
            f"views used: {self.n_views} (rejected {self.n_rejected})",
            f"RMS reprojection error: left {self.rms_left_px:.3f} px, right {self.rms_right_px:.3f} px, "
            f"stereo {self.rms_stereo_px:.3f} px",
            f"baseline: {self.baseline_mm:.3f} mm",
            "worst views (px): " + ", ".join(f"{e:.3f}" for e in sorted(self.per_view_rms_px)[-3:]),
        ]


def find_corners(image: np.ndarray, pattern: tuple[int, int]) -> np.ndarray | None:
    """Sub-pixel inner corners (N, 1, 2) float32 of a checkerboard with ``pattern`` = (columns,
    rows) inner corners, or None when the whole board is not visible."""
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    found, corners = cv2.findChessboardCorners(
        gray, pattern, flags=cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE
    )
    if not found:
        return None
    win = max(3, int(round(gray.shape[1] / 640 * 5)))
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 50, 1e-4)
    return cv2.cornerSubPix(gray, corners, (win, win), (-1, -1), criteria)


def design_sensor_pose(r: np.ndarray, t: np.ndarray, camera_z_mm: float) -> tuple[np.ndarray, np.ndarray]:
    """(r_sensor_left, t_sensor_left) with X_sensor = r_sensor_left @ X_left + t_sensor_left, from
    the stereo extrinsics (X_right = r X_left + t) and the design height of the cameras."""
    c_right = -r.T @ t  # right optical centre in the left camera frame
    x = c_right / np.linalg.norm(c_right)
    z = np.array([0.0, 0.0, 1.0]) + r.T @ np.array([0.0, 0.0, 1.0])
    z -= (z @ x) * x
    z /= np.linalg.norm(z)
    y = np.cross(z, x)
    rot = np.stack([x, y, z])  # rows: sensor axes in the left frame
    origin = 0.5 * c_right - camera_z_mm * z  # the midpoint sits at (0, 0, camera_z_mm)
    return rot, -rot @ origin


def calibrate_stereo(
    pairs: list[tuple[np.ndarray, np.ndarray]],
    pattern: tuple[int, int],
    square_mm: float,
    sensor_id: str,
    camera_z_mm: float = -8.0,
    force_gain_n_per_mm: float = FORCE_GAIN_N_PER_MM,
) -> tuple[StereoCalibration, CalibrationReport]:
    """Calibrate from (left, right) image pairs of a checkerboard; raises ``ValueError`` naming
    the problem when too few usable views are given or the images disagree in size."""
    if square_mm <= 0:
        raise ValueError(f"square_mm must be > 0, got {square_mm}")
    if not pairs:
        raise ValueError("no image pairs given")
    hw = pairs[0][0].shape[:2]
    obj = checkerboard_points(pattern, square_mm).astype(np.float32).reshape(-1, 1, 3)
    objs, pts_l, pts_r = [], [], []
    rejected = 0
    for k, (left, right) in enumerate(pairs):
        if left.shape[:2] != hw or right.shape[:2] != hw:
            raise ValueError(f"pair {k}: image sizes {left.shape[:2]} / {right.shape[:2]} differ from {hw}")
        cl, cr = find_corners(left, pattern), find_corners(right, pattern)
        if cl is None or cr is None:
            rejected += 1
            continue
        # A board whose squares are symmetric under a half turn can be reported from either end;
        # each camera's order alone is fine (it is the board turned by 180 deg), but a stereo pair
        # must agree: compare the first->last corner directions and reverse the right one if needed.
        dl, dr = cl[-1, 0] - cl[0, 0], cr[-1, 0] - cr[0, 0]
        if float(dl @ dr) < 0:
            cr = cr[::-1].copy()
        objs.append(obj)
        pts_l.append(cl)
        pts_r.append(cr)
    if len(objs) < MIN_VIEWS:
        raise ValueError(
            f"the {pattern[0]}x{pattern[1]} checkerboard was found in both images of only {len(objs)} of "
            f"{len(pairs)} pairs; need at least {MIN_VIEWS} (whole board visible to both cameras, varied poses)"
        )
    size = (hw[1], hw[0])
    rms_l, k_l, d_l, _, _ = cv2.calibrateCamera(objs, pts_l, size, None, None)
    rms_r, k_r, d_r, _, _ = cv2.calibrateCamera(objs, pts_r, size, None, None)
    criteria = (cv2.TERM_CRITERIA_EPS + cv2.TERM_CRITERIA_MAX_ITER, 100, 1e-6)
    rms, k_l, d_l, k_r, d_r, r, t, _, _, _, _, per_view = cv2.stereoCalibrateExtended(
        objs, pts_l, pts_r, k_l, d_l, k_r, d_r, size, None, None,
        flags=cv2.CALIB_USE_INTRINSIC_GUESS, criteria=criteria,
    )
    t = t.reshape(3)
    r_sl, t_sl = design_sensor_pose(r, t, camera_z_mm)
    calib = StereoCalibration(
        sensor_id=sensor_id, image_hw=tuple(hw), k_left=k_l, d_left=d_l.reshape(-1), k_right=k_r,
        d_right=d_r.reshape(-1), r=r, t=t, r_sensor_left=r_sl, t_sensor_left=t_sl,
        force_gain_n_per_mm=force_gain_n_per_mm, rms_reprojection_px=float(rms),
        notes=f"checkerboard {pattern[0]}x{pattern[1]} inner corners, {square_mm} mm squares, {len(objs)} views; "
        f"sensor frame from design camera_z_mm={camera_z_mm}",
    )
    report = CalibrationReport(
        n_views=len(objs), n_rejected=rejected, rms_left_px=float(rms_l), rms_right_px=float(rms_r),
        rms_stereo_px=float(rms), baseline_mm=float(np.linalg.norm(t)),
        per_view_rms_px=[float(np.sqrt((e**2).mean())) for e in np.asarray(per_view).reshape(len(objs), -1)],
    )
    return calib, report
