"""Tactile image renderer: the BioTip's two inner cameras looking at the marker dome.

Used by the simulator to produce the six tactile images, and by the tests of the real stereo
pipeline (:mod:`.stereo`) as a stand-in for the hardware: images rendered here from a known marker
cloud through known cameras must give that cloud back.

Frames and units: marker coordinates are millimetres in the sensor frame of
:mod:`lerobot_dextac.tactile.biotip` (origin at the dome sphere's centre, +z outward through the
apex). Each camera is an OpenCV pinhole (x right, y down, z along the optical axis); with zero
rotation its axes coincide with the sensor axes, so both cameras look along +z at the gel from
below the dome. Pixel coordinates follow OpenCV: pixel (u, v) = (column, row), integer values at
pixel centres.

How a frame is drawn (CPU time per stereo pair, one core: ~0.2 ms at 96x128, ~1 ms at 480x640):
markers are projected with ``cv2.projectPoints`` (distortion included), each one is splatted
bilinearly onto its four neighbouring pixels (so the weight centroid is exactly the projected
sub-pixel point), the impulse image is blurred with ``cv2.GaussianBlur`` (which keeps the centroid)
and subtracted, tinted, from a cached image of the lit gel. Markers that fall outside the image are
dropped rather than clipped (clipping paints streaks on the border); lost markers (NaN) are not drawn.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import cv2
import numpy as np

from lerobot_dextac.features import DEFAULT_IMAGE_HW, PAPER_IMAGE_HW
from lerobot_dextac.tactile.biotip import DOME_HALF_ANGLE_DEG, DOME_RADIUS_MM
from lerobot_dextac.task_settings import check_image_hw

# The gel cap is drawn a little wider than the marker field so edge markers sit on lit gel, not
# on the dark housing rim.
_GEL_HALF_ANGLE_DEG = DOME_HALF_ANGLE_DEG + 8.0


@dataclass(frozen=True)
class StereoRig:
    """The two pinhole cameras inside one BioTip fingertip.

    Intrinsics are derived from the image size and the vertical field of view, so the same rig
    renders at any resolution (96x128 for the policy, 480x640 as in the paper). Extrinsics are
    given in the sensor frame (mm): the cameras sit ``baseline_mm`` apart along x, centred on the
    z axis at ``camera_z_mm`` (below the dome's sphere centre), optionally rotated by ``*_rvec``
    (Rodrigues vector, camera -> sensor rotation, rad).
    """

    baseline_mm: float = 6.0
    camera_z_mm: float = -8.0
    # Vertical field of view (wide-angle lens); with 4:3 images the horizontal one is wider. 100 deg
    # covers the whole cap (rim at DOME_HALF_ANGLE_DEG = 80 deg from the sphere centre) from both
    # cameras with a margin of ~35 px at 640x480 for dot size and gel motion.
    fov_y_deg: float = 100.0
    left_rvec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    right_rvec: tuple[float, float, float] = (0.0, 0.0, 0.0)
    # OpenCV distortion (k1, k2, p1, p2, k3), same for both cameras; zero by default.
    dist_coeffs: tuple[float, ...] = (0.0, 0.0, 0.0, 0.0, 0.0)
    # Marker dot: Gaussian sigma in pixels at 640 px image width (scaled with the width, floor 0.7 px).
    dot_sigma_px_at_640: float = 1.6
    # Dot colour subtracted from the gel at the dot's centre, per RGB channel (0..255): dark blue-black.
    dot_rgb: tuple[int, int, int] = (150, 140, 95)
    # Light directions are fixed in the sensor frame; the gel colour comes from them (see _gel_background).
    lights: tuple[tuple[tuple[float, float, float], tuple[float, float, float]], ...] = field(
        default=(
            ((0.8, 0.0, 0.6), (150.0, 95.0, 70.0)),  # warm LED on the +x side
            ((-0.6, 0.6, 0.5), (80.0, 120.0, 150.0)),  # cool LED on the -x/+y side
            ((-0.3, -0.8, 0.5), (90.0, 140.0, 90.0)),  # greenish LED on the -y side
        )
    )
    ambient_rgb: tuple[float, float, float] = (70.0, 70.0, 75.0)

    @classmethod
    def default(cls) -> StereoRig:
        return cls()

    # ---- geometry -------------------------------------------------------------------------

    def camera_matrix(self, hw: tuple[int, int] = DEFAULT_IMAGE_HW) -> np.ndarray:
        """3x3 intrinsics K for an image of ``hw`` = (height, width) pixels; square pixels,
        principal point at the image centre."""
        h, w = check_image_hw("hw", hw)
        f = 0.5 * h / np.tan(np.radians(self.fov_y_deg) / 2.0)
        return np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, (h - 1) / 2.0], [0.0, 0.0, 1.0]])

    def camera_centre_mm(self, side: str) -> np.ndarray:
        """Optical centre of the ``left`` (-x) or ``right`` (+x) camera, mm, sensor frame."""
        sign = {"left": -1.0, "right": 1.0}.get(side)
        if sign is None:
            raise ValueError(f"side must be 'left' or 'right', got {side!r}")
        return np.array([sign * self.baseline_mm / 2.0, 0.0, self.camera_z_mm])

    def sensor_to_camera(self, side: str) -> tuple[np.ndarray, np.ndarray]:
        """(R, t) with X_cam = R @ X_sensor + t (mm)."""
        rvec = self.left_rvec if side == "left" else self.right_rvec
        r_cam_to_sensor, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
        r = r_cam_to_sensor.T
        return r, -r @ self.camera_centre_mm(side)

    def stereo_extrinsics(self) -> tuple[np.ndarray, np.ndarray]:
        """(R, T) of the right camera relative to the left one, OpenCV's stereoCalibrate
        convention: X_right = R @ X_left + T (mm)."""
        rl, tl = self.sensor_to_camera("left")
        rr, tr = self.sensor_to_camera("right")
        r = rr @ rl.T
        return r, tr - r @ tl

    def project(self, points_mm: np.ndarray, side: str, hw: tuple[int, int] = DEFAULT_IMAGE_HW) -> np.ndarray:
        """Pixel coordinates (N, 2) of sensor-frame points (N, 3) mm; NaN for NaN input and for
        points behind the camera."""
        pts = np.asarray(points_mm, dtype=np.float64).reshape(-1, 3)
        out = np.full((len(pts), 2), np.nan)
        r, t = self.sensor_to_camera(side)
        z_cam = pts @ r[2] + t[2]
        ok = np.isfinite(pts).all(axis=1) & (z_cam > 1e-6)
        if ok.any():
            rvec, _ = cv2.Rodrigues(r)
            uv, _ = cv2.projectPoints(
                pts[ok].reshape(-1, 1, 3), rvec, t, self.camera_matrix(hw), np.asarray(self.dist_coeffs, float)
            )
            out[ok] = uv.reshape(-1, 2)
        return out

    def dot_sigma_px(self, hw: tuple[int, int]) -> float:
        return max(0.7, self.dot_sigma_px_at_640 * hw[1] / 640.0)


@functools.lru_cache(maxsize=32)
def _gel_background(rig: StereoRig, side: str, hw: tuple[int, int]) -> np.ndarray:
    """Image of the lit, marker-free gel seen by one camera (HxWx3 uint8), cached per rig/side/size.

    Each pixel's ray is intersected with the dome sphere; on the cap the colour is ambient plus
    Lambertian light from fixed coloured LEDs (the look of a lit gel), outside the cap the dark
    housing. A mild vignette is applied around the principal point."""
    h, w = hw
    k = rig.camera_matrix(hw)
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    # Undistort so the background bends with the lens exactly like the markers do.
    norm = cv2.undistortPoints(pix, k, np.asarray(rig.dist_coeffs, float)).reshape(-1, 2)
    d_cam = np.concatenate([norm, np.ones((len(norm), 1))], axis=1)
    r, _ = rig.sensor_to_camera(side)
    d = d_cam @ r  # rows: r.T @ d_cam, ray directions in the sensor frame
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    c = rig.camera_centre_mm(side)
    # |c + s d| = R: s = -c.d + sqrt((c.d)^2 - |c|^2 + R^2); the camera is inside the sphere.
    cd = d @ c
    disc = cd**2 - c @ c + DOME_RADIUS_MM**2
    s = -cd + np.sqrt(np.clip(disc, 0.0, None))
    p = c + s[:, None] * d
    n = p / DOME_RADIUS_MM
    on_gel = (disc > 0) & (n[:, 2] >= np.cos(np.radians(_GEL_HALF_ANGLE_DEG)))
    col = np.tile(np.asarray(rig.ambient_rgb, dtype=np.float64), (len(n), 1))
    for direction, rgb in rig.lights:
        ldir = np.asarray(direction, dtype=np.float64)
        ldir /= np.linalg.norm(ldir)
        # Seen from inside, the gel is lit through its inner surface: brightness follows n.l.
        col += np.clip(n @ ldir, 0.0, None)[:, None] * np.asarray(rgb)[None, :]
    col[~on_gel] = (28.0, 26.0, 30.0)
    r2 = ((u - k[0, 2]) ** 2 + (v - k[1, 2]) ** 2).reshape(-1) / (0.5 * (h**2 + w**2) / 4.0)
    col *= (1.0 - 0.25 * np.clip(r2, 0.0, 1.0))[:, None]
    # The dots are subtracted from this image: keep it bright enough on the gel not to saturate at 0.
    col[on_gel] = np.maximum(col[on_gel], np.asarray(rig.dot_rgb) + 10.0)
    img = np.clip(np.round(col), 0, 255).astype(np.uint8).reshape(h, w, 3)
    img.setflags(write=False)
    return img


@functools.lru_cache(maxsize=32)
def _render_params(rig: StereoRig, hw: tuple[int, int]):
    k = rig.camera_matrix(hw)
    dist = np.asarray(rig.dist_coeffs, dtype=np.float64)
    cams = {}
    for side in ("left", "right"):
        r, t = rig.sensor_to_camera(side)
        rvec, _ = cv2.Rodrigues(r)
        # 3x4 projection K [R | t], used directly when there is no lens distortion.
        cams[side] = (r, t, rvec, k @ np.hstack([r, t[:, None]]))
    sigma = rig.dot_sigma_px(hw)
    ksize = 2 * int(np.ceil(3.0 * sigma)) + 1
    # Splat weight that gives the blurred dot a peak of 255 (2-D Gaussian peak is 1/(2 pi s^2)).
    gain = np.float32(2.0 * np.pi * sigma**2 * 255.0)
    tint = tuple(float(c) / 255.0 for c in rig.dot_rgb)
    return k, dist, bool(np.any(dist != 0)), cams, sigma, ksize, gain, tint


def _project_for_render(pts: np.ndarray, cam, k, dist, distorted: bool) -> np.ndarray:
    r, t, rvec, p = cam
    if distorted:
        uv, _ = cv2.projectPoints(pts.reshape(-1, 1, 3), rvec, t, k, dist)
        return uv.reshape(-1, 2)
    # Plain pinhole: one matrix product is ~15x cheaper than cv2.projectPoints' per-call overhead.
    x = pts @ p[:, :3].T + p[:, 3]
    return x[:, :2] / x[:, 2:3]


@functools.lru_cache(maxsize=32)
def _canvas_background(rig: StereoRig, hw: tuple[int, int], gap: int) -> np.ndarray:
    """[left gel | gap | right gel] background, (H, 2W + gap, 3) uint8: both images are drawn on
    one canvas (one blur, one tint, one subtraction per pair); the zero gap, wider than the blur
    kernel, keeps the two images from bleeding into each other."""
    h, w = hw
    canvas = np.zeros((h, 2 * w + gap, 3), dtype=np.uint8)
    canvas[:, :w] = _gel_background(rig, "left", hw)
    canvas[:, w + gap :] = _gel_background(rig, "right", hw)
    canvas.setflags(write=False)
    return canvas


def _render_pair(markers: np.ndarray, rig: StereoRig, hw: tuple[int, int], noise_std: float,
                 rng: np.random.Generator | None) -> tuple[np.ndarray, np.ndarray]:
    h, w = hw
    k, dist, distorted, cams, sigma, ksize, gain, tint = _render_params(rig, hw)
    gap = ksize
    canvas = _canvas_background(rig, hw, gap).copy()
    pts = markers[np.isfinite(markers).all(axis=1)]
    xs, ys = [], []
    for side, x_offset in (("left", 0), ("right", w + gap)):
        cam = cams[side]
        r, t = cam[0], cam[1]
        # In front of the camera only (projectPoints would mirror points behind it into the image).
        front = pts[pts @ r[2] + t[2] > 1e-6]
        if not len(front):
            continue
        uv = _project_for_render(front, cam, k, dist, distorted)
        # Drop (not clip) markers whose 2x2 splat footprint leaves the image.
        keep = (uv[:, 0] >= 0) & (uv[:, 0] < w - 1) & (uv[:, 1] >= 0) & (uv[:, 1] < h - 1)
        xs.append(uv[keep, 0] + x_offset)
        ys.append(uv[keep, 1])
    if xs and sum(len(x) for x in xs):
        u, v = np.concatenate(xs), np.concatenate(ys)
        x0, y0 = np.floor(u), np.floor(v)
        # Draw only inside the markers' bounding box plus the blur radius: at 640x480 the dots
        # cover about half of each frame, and the blur is the dominant cost.
        pad = ksize // 2 + 1
        bx0, by0 = max(int(x0.min()) - pad, 0), max(int(y0.min()) - pad, 0)
        bx1, by1 = min(int(x0.max()) + 2 + pad, canvas.shape[1]), min(int(y0.max()) + 2 + pad, h)
        bw, bh = bx1 - bx0, by1 - by0
        fx = (u - x0).astype(np.float32)
        fy = (v - y0).astype(np.float32)
        idx = (y0.astype(np.int64) - by0) * bw + (x0.astype(np.int64) - bx0)
        splat = np.zeros(bh * bw, dtype=np.float32)
        # Four sequential fancy-index adds (exact bilinear splat: the weights' centroid is the
        # sub-pixel point). Two markers sharing a corner pixel in the same pass would overwrite
        # each other; that needs dots under a pixel apart (only at policy resolution, harmless).
        splat[idx] += gain * (1 - fx) * (1 - fy)
        splat[idx + 1] += gain * fx * (1 - fy)
        splat[idx + bw] += gain * (1 - fx) * fy
        splat[idx + bw + 1] += gain * fx * fy
        dark = cv2.GaussianBlur(splat.reshape(bh, bw), (ksize, ksize), sigma, borderType=cv2.BORDER_CONSTANT)
        # Per-channel tint as three saturating float->uint8 scalings (cheaper than cv2.transform).
        dark_rgb = cv2.merge([cv2.convertScaleAbs(dark, alpha=a) for a in tint])
        roi = canvas[by0:by1, bx0:bx1]
        cv2.subtract(roi, dark_rgb, dst=roi)
    left, right = canvas[:, :w], canvas[:, w + gap :]
    if noise_std > 0:
        rng = rng if rng is not None else np.random.default_rng(0)
        left = cv2.add(left, rng.normal(0.0, noise_std, size=left.shape).astype(np.float32), dtype=cv2.CV_8U)
        right = cv2.add(right, rng.normal(0.0, noise_std, size=right.shape).astype(np.float32), dtype=cv2.CV_8U)
    return np.ascontiguousarray(left), np.ascontiguousarray(right)


def render_stereo(
    markers_mm: np.ndarray,
    rig: StereoRig | None = None,
    hw: tuple[int, int] = DEFAULT_IMAGE_HW,
    noise_std: float = 0.0,
    rng: np.random.Generator | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Render one BioTip's (left, right) tactile images, each HxWx3 uint8 (RGB), C-contiguous.

    ``markers_mm``: (N, 3) current marker positions, mm, sensor frame; rows with NaN (lost markers)
    are not drawn. ``hw``: (height, width) pixels, default (96, 128); the paper uses (480, 640).
    ``noise_std``: optional additive Gaussian pixel noise (grey levels), drawn from ``rng`` (seeded
    0 when not given, so a render is deterministic; pass a generator for noise that changes per frame).
    """
    rig = rig if rig is not None else _DEFAULT_RIG
    hw = check_image_hw("hw", hw)
    markers = np.asarray(markers_mm, dtype=np.float64)
    if markers.ndim != 2 or markers.shape[1] != 3:
        raise ValueError(f"markers_mm must have shape (N, 3) in mm, got {markers.shape}")
    return _render_pair(markers, rig, hw, noise_std, rng)


_DEFAULT_RIG = StereoRig()

__all__ = ["StereoRig", "render_stereo", "DEFAULT_IMAGE_HW", "PAPER_IMAGE_HW"]
