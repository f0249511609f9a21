"""Known inputs for testing the tactile pipeline without hardware: pressed marker clouds with an
analytic deformation, and checkerboard views through known cameras for stereo calibration.

Not the simulator's gel model (:mod:`.gel_model`): a simple, exactly known deformation is what a
test of the *measurement* needs. Units: mm, sensor frame of :mod:`.biotip`.
"""

from __future__ import annotations

import numpy as np

from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM, dome_markers


def press_cloud(
    reference_mm: np.ndarray | None = None,
    contact_xy_mm: tuple[float, float] = (0.0, 0.0),
    depth_mm: float = 1.0,
    sigma_mm: float = 2.0,
    shear_mm: tuple[float, float] = (0.0, 0.0),
) -> np.ndarray:
    """Markers after a round indenter pressed at ``contact_xy_mm`` (projected on the dome).

    Each marker moves inward along the dome normal by ``depth_mm * g`` and tangentially by
    ``shear_mm * g`` (x, y components), with g = exp(-d^2 / 2 sigma^2) and d the marker's distance to
    the contact point on the dome. Returns (N, 3) mm."""
    ref = dome_markers() if reference_mm is None else np.asarray(reference_mm, dtype=np.float64)
    cx, cy = contact_xy_mm
    cz = np.sqrt(max(DOME_RADIUS_MM**2 - cx * cx - cy * cy, 0.0))
    c = np.array([cx, cy, cz])
    d2 = ((ref - c) ** 2).sum(axis=1)
    g = np.exp(-d2 / (2.0 * sigma_mm**2))
    normal = ref / np.linalg.norm(ref, axis=1, keepdims=True)
    shear = np.array([shear_mm[0], shear_mm[1], 0.0])
    # Keep the shear tangential to the dome at each marker.
    shear_t = shear[None, :] - (normal @ shear)[:, None] * normal
    return ref - depth_mm * g[:, None] * normal + g[:, None] * shear_t


def checkerboard_points(pattern: tuple[int, int] = (7, 5), square_mm: float = 1.5) -> np.ndarray:
    """Inner-corner positions of a checkerboard in its own plane (z = 0), mm, OpenCV's row-major
    corner order for ``pattern`` = (columns, rows) of inner corners. Shape (cols*rows, 3)."""
    cols, rows = pattern
    grid = np.zeros((rows * cols, 3))
    grid[:, :2] = np.mgrid[0:cols, 0:rows].T.reshape(-1, 2) * square_mm
    return grid


def checkerboard_rays(k: np.ndarray, dist: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    """Viewing ray (H*W, 3) of every pixel centre of a camera (camera frame, z = 1), found by
    undistorting the pixel (exact inverse of the lens model). Reusable for every board pose."""
    import cv2

    h, w = hw
    u, v = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
    pix = np.stack([u, v], axis=-1).reshape(-1, 1, 2)
    ray = cv2.undistortPoints(pix, np.asarray(k, np.float64), np.asarray(dist, np.float64)).reshape(-1, 2)
    return np.concatenate([ray, np.ones((len(ray), 1))], axis=1).astype(np.float32)


_TEXELS_PER_MM = 40.0


def _board_texture(pattern: tuple[int, int], square_mm: float) -> np.ndarray:
    """Checkerboard texture (float32), one extra square around the inner corners; texel (0, 0)
    is the board point (-square_mm, -square_mm)."""
    import cv2

    cols, rows = pattern
    n = int(round(square_mm * _TEXELS_PER_MM))
    tiles = (np.add.outer(np.arange(rows + 1), np.arange(cols + 1)) % 2 == 0)
    tex = np.where(np.kron(tiles, np.ones((n, n))), 220.0, 30.0).astype(np.float32)
    # Slight blur: the board is sampled by bilinear lookup, this keeps the edges anti-aliased.
    return cv2.GaussianBlur(tex, (0, 0), 0.7)


def render_checkerboard(
    rays: np.ndarray,
    hw: tuple[int, int],
    rvec: np.ndarray,
    tvec: np.ndarray,
    pattern: tuple[int, int] = (7, 5),
    square_mm: float = 1.5,
    rng: np.random.Generator | None = None,
    noise_std: float = 2.0,
) -> np.ndarray:
    """Grey (H, W) uint8 image of a checkerboard seen by one camera whose pixel ``rays`` come from
    :func:`checkerboard_rays`.

    ``rvec``/``tvec`` place the board in the camera frame (board -> camera, OpenCV convention, mm).
    Each pixel's ray is intersected with the board plane and the board texture is looked up there
    (``cv2.remap``), so lens distortion is reproduced exactly; outside the board is grey."""
    import cv2

    h, w = hw
    r, _ = cv2.Rodrigues(np.asarray(rvec, dtype=np.float64))
    t = np.asarray(tvec, dtype=np.float64).reshape(3)
    n = r[:, 2].astype(np.float32)  # board normal in the camera frame
    denom = rays @ n
    with np.errstate(divide="ignore", invalid="ignore"):
        lam = np.float32(n @ t) / denom
    lam[~(lam > 0)] = np.nan  # behind the camera or parallel
    p_board = (rays * lam[:, None] - t.astype(np.float32)) @ r.astype(np.float32)
    tex = _board_texture(pattern, square_mm)
    # Point sampling a sharp texture aliases when one pixel covers several texels: pre-filter with
    # the pixel footprint (mm per pixel ~ ray spacing x distance) so edges are area-averaged.
    mid = (h // 2) * w + w // 2
    mm_per_px = float(np.nanmedian(lam)) * float(np.linalg.norm(rays[mid + 1] - rays[mid]))
    sigma = 0.5 * mm_per_px * _TEXELS_PER_MM
    if np.isfinite(sigma) and sigma > 0.7:
        tex = cv2.GaussianBlur(tex, (0, 0), sigma)
    # Texel centres: texel k covers [k, k+1) / TEXELS_PER_MM - square_mm on the board.
    map_x = ((p_board[:, 0] + square_mm) * _TEXELS_PER_MM - 0.5).reshape(h, w)
    map_y = ((p_board[:, 1] + square_mm) * _TEXELS_PER_MM - 0.5).reshape(h, w)
    map_x = np.nan_to_num(map_x, nan=-1e6).astype(np.float32)
    map_y = np.nan_to_num(map_y, nan=-1e6).astype(np.float32)
    img = cv2.remap(tex, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=150.0)
    if rng is not None and noise_std > 0:
        img = img + rng.normal(0.0, noise_std, size=img.shape).astype(np.float32)
    return np.clip(np.round(img), 0, 255).astype(np.uint8)
