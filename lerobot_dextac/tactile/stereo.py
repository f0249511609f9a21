"""Real BioTip pipeline: stereo images -> 415-marker cloud -> force and CoP (eqs. 1-4).

Per frame and sensor:

1. **detect** dark marker dots in each image: morphological black-hat (removes the smooth gel
   lighting), threshold, ``cv2.connectedComponentsWithStats``, then a darkness-weighted centroid per
   blob (sub-pixel); blobs that touch the border or have implausible areas are dropped;
2. **rectify** the centroids with the stereo calibration (``cv2.undistortPoints`` with R1/P1, R2/P2
   from ``cv2.stereoRectify``), so matching pairs share a row;
3. **match and track**: every marker i is predicted at its last tracked position, projected into
   both rectified images and takes the nearest detection in each, accepted only inside a gate (a
   fraction of that marker's neighbour spacing), when the second-nearest detection is clearly
   farther (ratio test), when no other marker claims the same detection, when both rows agree
   (epipolar check), and when the dot's area is close to its area at tare with the same left/right
   balance (a dot cut by a smudge or merged with a neighbour has a wrong centre). Markers still
   unmatched are predicted from their matched neighbours' displacement and matched again (a fast
   press is followed from the outside in); a marker whose displacement disagrees grossly with its
   neighbours' is dropped. Anything else stays NaN: lost or ambiguous markers are masked, never
   invented;
4. **triangulate** the pairs (``cv2.triangulatePoints`` with P1/P2) and move them to the sensor frame;
5. **equations (1)-(4)** of :mod:`.biotip` against the reference cloud P_i(0) captured by
   :meth:`BioTipTracker.tare` (when the sensor connects).

Units: mm in the sensor frame of :mod:`.biotip` (origin at the dome sphere's centre, +z outward);
camera frames are OpenCV's (x right, y down, z forward), pixel coordinates (u, v) = (column, row).
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
from dataclasses import dataclass, field
from pathlib import Path

import cv2
import numpy as np

from lerobot_dextac.tactile.biotip import FORCE_GAIN_N_PER_MM, N_MARKERS, TactileReading, dome_markers, read_markers

CALIBRATION_FORMAT = "lerobot_dextac.biotip_stereo/1"


class StereoCalibrationError(ValueError):
    """A stereo calibration file is missing, corrupted, or belongs to another sensor."""


# ----------------------------------------------------------------------------------------------
# Calibration
# ----------------------------------------------------------------------------------------------


@dataclass
class StereoCalibration:
    """One BioTip's stereo calibration.

    ``k_*`` 3x3 intrinsics (px), ``d_*`` OpenCV distortion coefficients, ``r``/``t``: right camera
    relative to the left one (X_right = r @ X_left + t, mm; OpenCV's stereoCalibrate convention),
    ``r_sensor_left``/``t_sensor_left``: left camera pose in the sensor frame
    (X_sensor = r_sensor_left @ X_left + t_sensor_left, mm). ``image_hw``: (height, width) px of
    each camera image. ``sensor_id`` names the physical sensor (checked against the config so a file
    from another fingertip is refused). ``rms_reprojection_px`` is what calibration achieved.
    """

    sensor_id: str
    image_hw: tuple[int, int]
    k_left: np.ndarray
    d_left: np.ndarray
    k_right: np.ndarray
    d_right: np.ndarray
    r: np.ndarray
    t: np.ndarray
    r_sensor_left: np.ndarray
    t_sensor_left: np.ndarray
    force_gain_n_per_mm: float = FORCE_GAIN_N_PER_MM
    rms_reprojection_px: float = float("nan")
    notes: str = ""
    # Derived by __post_init__ (cv2.stereoRectify): rectifying rotations and projections.
    r1: np.ndarray = field(init=False, repr=False)
    r2: np.ndarray = field(init=False, repr=False)
    p1: np.ndarray = field(init=False, repr=False)
    p2: np.ndarray = field(init=False, repr=False)
    q: np.ndarray = field(init=False, repr=False)  # rectified (u, v, disparity, 1) -> X_rect (mm)

    def __post_init__(self):
        self.image_hw = (int(self.image_hw[0]), int(self.image_hw[1]))
        self.k_left, self.k_right = (np.asarray(k, np.float64).reshape(3, 3) for k in (self.k_left, self.k_right))
        self.d_left, self.d_right = (np.asarray(d, np.float64).reshape(-1) for d in (self.d_left, self.d_right))
        self.r = np.asarray(self.r, np.float64).reshape(3, 3)
        self.t = np.asarray(self.t, np.float64).reshape(3)
        self.r_sensor_left = np.asarray(self.r_sensor_left, np.float64).reshape(3, 3)
        self.t_sensor_left = np.asarray(self.t_sensor_left, np.float64).reshape(3)
        self._validate()
        h, w = self.image_hw
        # alpha=-1 default scaling; points are rectified, not images, so the crop does not matter.
        self.r1, self.r2, self.p1, self.p2, self.q, _, _ = cv2.stereoRectify(
            self.k_left, self.d_left, self.k_right, self.d_right, (w, h), self.r, self.t, flags=cv2.CALIB_ZERO_DISPARITY
        )
        # Rectified-left -> sensor: X_s = R_sl R1^T X_rect + t_sl.
        self.r_sensor_rect = self.r_sensor_left @ self.r1.T

    def _validate(self):
        def bad(msg):
            raise StereoCalibrationError(f"stereo calibration of sensor {self.sensor_id!r}: {msg}")

        for name in ("k_left", "k_right", "r", "t", "r_sensor_left", "t_sensor_left", "d_left", "d_right"):
            if not np.isfinite(getattr(self, name)).all():
                bad(f"{name} contains NaN/inf")
        for name in ("k_left", "k_right"):
            k = getattr(self, name)
            if not (k[0, 0] > 0 and k[1, 1] > 0 and k[2, 2] == 1.0 and k[2, 0] == 0 and k[2, 1] == 0):
                bad(f"{name} is not a camera matrix (fx, fy > 0, last row 0 0 1): {k.tolist()}")
        for name in ("r", "r_sensor_left"):
            m = getattr(self, name)
            if not (np.allclose(m @ m.T, np.eye(3), atol=1e-6) and abs(np.linalg.det(m) - 1) < 1e-6):
                bad(f"{name} is not a rotation matrix")
        if not 0.5 < np.linalg.norm(self.t) < 100.0:
            bad(f"baseline |t| = {np.linalg.norm(self.t):.3f} mm is outside 0.5..100 mm (units must be mm)")
        if min(self.image_hw) < 8:
            bad(f"image_hw {self.image_hw} is too small")
        if len(self.d_left) not in (4, 5, 8, 12, 14) or len(self.d_right) not in (4, 5, 8, 12, 14):
            bad("distortion vectors must have 4, 5, 8, 12 or 14 coefficients (OpenCV)")
        if not self.force_gain_n_per_mm > 0:
            bad(f"force_gain_n_per_mm must be > 0, got {self.force_gain_n_per_mm}")

    # ---- construction ------------------------------------------------------------------------

    @classmethod
    def from_rig(cls, rig, hw: tuple[int, int], sensor_id: str = "sim") -> StereoCalibration:
        """The exact calibration of a :class:`~lerobot_dextac.tactile.render.StereoRig` (known cameras)."""
        k = rig.camera_matrix(hw)
        dist = np.asarray(rig.dist_coeffs, np.float64)
        r, t = rig.stereo_extrinsics()
        r_ls, t_ls = rig.sensor_to_camera("left")  # X_l = r_ls X_s + t_ls
        return cls(
            sensor_id=sensor_id, image_hw=tuple(hw), k_left=k, d_left=dist, k_right=k.copy(), d_right=dist.copy(),
            r=r, t=t, r_sensor_left=r_ls.T, t_sensor_left=-r_ls.T @ t_ls, rms_reprojection_px=0.0,
            notes="exact, from a StereoRig",
        )

    # ---- files -------------------------------------------------------------------------------

    def to_dict(self) -> dict:
        body = {
            "sensor_id": self.sensor_id,
            "image_hw": list(self.image_hw),
            "k_left": self.k_left.tolist(), "d_left": self.d_left.tolist(),
            "k_right": self.k_right.tolist(), "d_right": self.d_right.tolist(),
            "r": self.r.tolist(), "t_mm": self.t.tolist(),
            "r_sensor_left": self.r_sensor_left.tolist(), "t_sensor_left_mm": self.t_sensor_left.tolist(),
            "force_gain_n_per_mm": float(self.force_gain_n_per_mm),
            "rms_reprojection_px": float(self.rms_reprojection_px),
            "notes": self.notes,
        }
        return {"format": CALIBRATION_FORMAT, "checksum": _checksum(body), **body}

    def save(self, path: str | Path) -> Path:
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(path.suffix + ".tmp")
        tmp.write_text(json.dumps(self.to_dict(), indent=2))
        tmp.replace(path)  # atomic: an interrupted save never leaves half a file
        return path

    @classmethod
    def load(cls, path: str | Path, expected_sensor_id: str | None = None) -> StereoCalibration:
        """Load and check a calibration file. Raises :class:`StereoCalibrationError` naming the file
        when it is missing, not JSON, of another format, fails its checksum (edited or truncated),
        or belongs to another sensor than ``expected_sensor_id``."""
        path = Path(path)
        if not path.is_file():
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} not found; run `lerobot-dextac-calibrate-biotip "
                f"--sensor_id={expected_sensor_id or path.stem}` for this sensor"
            )
        try:
            data = json.loads(path.read_text())
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} is corrupted (not JSON: {err})"
            ) from None
        if not isinstance(data, dict) or data.get("format") != CALIBRATION_FORMAT:
            got = data.get("format") if isinstance(data, dict) else type(data).__name__
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} has format {got!r}, expected {CALIBRATION_FORMAT!r}"
            )
        body = {k: v for k, v in data.items() if k not in ("format", "checksum")}
        if data.get("checksum") != _checksum(body):
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} is corrupted (checksum mismatch: edited or truncated); "
                "recalibrate the sensor"
            )
        if expected_sensor_id is not None and body.get("sensor_id") != expected_sensor_id:
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} is for sensor {body.get('sensor_id')!r}, "
                f"but this fingertip is configured as {expected_sensor_id!r}"
            )
        try:
            return cls(
                sensor_id=body["sensor_id"],
                image_hw=tuple(body["image_hw"]),
                k_left=body["k_left"],
                d_left=body["d_left"],
                k_right=body["k_right"],
                d_right=body["d_right"],
                r=body["r"],
                t=body["t_mm"],
                r_sensor_left=body["r_sensor_left"],
                t_sensor_left=body["t_sensor_left_mm"],
                force_gain_n_per_mm=float(body.get("force_gain_n_per_mm", FORCE_GAIN_N_PER_MM)),
                rms_reprojection_px=float(body.get("rms_reprojection_px", float("nan"))),
                notes=str(body.get("notes", "")),
            )
        except (KeyError, TypeError, ValueError) as err:
            if isinstance(err, StereoCalibrationError):
                raise StereoCalibrationError(f"{err} (file {str(path)!r})") from None
            raise StereoCalibrationError(
                f"stereo calibration file {str(path)!r} is incomplete or malformed: {err!r}"
            ) from None


def _checksum(body: dict) -> str:
    return hashlib.sha256(json.dumps(body, sort_keys=True).encode()).hexdigest()[:16]


# ----------------------------------------------------------------------------------------------
# Detection
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class DetectorConfig:
    """Marker-dot detector. Sizes in pixels at 640 px image width; scaled to the actual width."""

    kernel_px_at_640: int = 9  # black-hat window: larger than a dot, smaller than the dot spacing
    threshold: int = 30  # grey levels of darkness (after black-hat) that count as a dot
    min_area_px_at_640: float = 4.0
    max_area_px_at_640: float = 120.0
    border_px: int = 1  # blobs touching this margin are cut by the border: biased, dropped


@functools.lru_cache(maxsize=8)
def _rect_kernel(k: int) -> np.ndarray:
    return cv2.getStructuringElement(cv2.MORPH_RECT, (k, k))


def detect_markers(
    image: np.ndarray,
    cfg: DetectorConfig = DetectorConfig(),
    roi: tuple[int, int, int, int] | None = None,
    return_area: bool = False,
) -> np.ndarray | tuple[np.ndarray, np.ndarray]:
    """Sub-pixel centres (N, 2) px (u, v) of the dark marker dots in one RGB or grey image
    (and their areas in px when ``return_area``).

    ``roi`` = (x0, y0, x1, y1) px limits the search to the part of the image where the gel is (the
    tracker passes the markers' bounding box): about half of a 640x480 frame is housing."""
    h_img, w_img = image.shape[:2]
    x0, y0 = 0, 0
    if roi is not None:
        x0, y0, x1, y1 = (int(v) for v in roi)
        x0, y0 = max(x0, 0), max(y0, 0)
        image = image[y0 : min(y1, h_img), x0 : min(x1, w_img)]
    gray = cv2.cvtColor(image, cv2.COLOR_RGB2GRAY) if image.ndim == 3 else image
    if gray.dtype != np.uint8:
        raise ValueError(f"tactile images must be uint8, got {gray.dtype}")
    h, w = gray.shape
    scale = w_img / 640.0
    k = max(3, int(round(cfg.kernel_px_at_640 * scale)) | 1)
    # Black-hat = closing - image: dark features smaller than the kernel, on any smooth lighting.
    dark = cv2.morphologyEx(gray, cv2.MORPH_BLACKHAT, _rect_kernel(k))
    _, mask = cv2.threshold(dark, cfg.threshold, 255, cv2.THRESH_BINARY)
    # Labels only: OpenCV's per-blob stats cost ~5x the labelling itself; the few thousand dot
    # pixels are summed per label below instead.
    n, labels = cv2.connectedComponents(mask, connectivity=8, ltype=cv2.CV_32S)
    if n <= 1:
        return (np.zeros((0, 2)), np.zeros(0)) if return_area else np.zeros((0, 2))
    xy = cv2.findNonZero(mask).reshape(-1, 2)
    xs, ys = xy[:, 0], xy[:, 1]
    lab = labels[ys, xs]
    # Weight = darkness above the threshold: goes to zero at the blob edge, so the pixel-level cut of
    # the mask does not pull the centroid (plain binary centroids are only pixel-accurate).
    wgt = dark[ys, xs].astype(np.float64) - (cfg.threshold - 1)
    area = np.bincount(lab, minlength=n)
    sw = np.maximum(np.bincount(lab, wgt, minlength=n), 1e-12)
    cu = np.bincount(lab, wgt * xs, minlength=n) / sw
    cv = np.bincount(lab, wgt * ys, minlength=n) / sw
    b = cfg.border_px
    # Blobs cut by the image border (not by the ROI, which lies inside the lit gel) are biased.
    gx, gy = xs + x0, ys + y0
    on_border = (gx < b) | (gy < b) | (gx >= w_img - b) | (gy >= h_img - b)
    touches = np.bincount(lab, on_border.astype(np.float64), minlength=n) > 0
    ok = (area >= cfg.min_area_px_at_640 * scale * scale) & (area <= cfg.max_area_px_at_640 * scale * scale) & ~touches
    ok[0] = False  # label 0 is the background
    centres = np.stack([cu[ok] + x0, cv[ok] + y0], axis=1)
    return (centres, area[ok].astype(np.float64)) if return_area else centres


# ----------------------------------------------------------------------------------------------
# Tracking
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrackerConfig:
    detector: DetectorConfig = DetectorConfig()
    gate_fraction: float = 0.45  # accept a detection within this fraction of the marker's neighbour spacing
    ratio: float = 1.6  # second-nearest detection must be this much farther than the nearest
    epipolar_tol_px_at_640: float = 1.5  # rectified rows of a pair must agree within this
    min_valid_fraction: float = 0.5  # below this the sensor reports itself unhealthy
    min_tare_fraction: float = 0.8  # tare refuses a reference with fewer markers found
    # A dot whose blob area left this range (x its area at tare) is partly covered or merged with
    # another: its centre would be wrong, so the marker is masked.
    area_ratio_range: tuple[float, float] = (0.75, 1.8)
    lr_area_tolerance: float = 1.6  # max change of the left/right blob-area ratio since tare
    propagation_passes: int = 3  # re-match passes predicting lost markers from their neighbours
    n_neighbours: int = 8
    consistency_mm: float = 1.0  # max deviation of a marker's displacement from its neighbours' median
    press_threshold_mm: float | None = None  # None: biotip.PRESS_THRESHOLD_MM


@dataclass
class StereoFrame:
    """Result of one stereo frame, sensor frame, mm."""

    markers_mm: np.ndarray  # (415, 3), NaN where lost or ambiguous
    reading: TactileReading
    healthy: bool

    @property
    def force_n(self) -> float:
        return self.reading.force_n

    @property
    def cop_mm(self) -> np.ndarray:
        return self.reading.cop_mm


class BioTipTracker:
    """Tracks one BioTip's 415 markers in its stereo images and applies eqs. (1)-(4).

    ``layout_mm``: nominal marker layout (N, 3) used to find the markers at :meth:`tare`
    (default :func:`~lerobot_dextac.tactile.biotip.dome_markers`). Index i always names the same
    marker as in the simulator and the datasets."""

    def __init__(
        self,
        calibration: StereoCalibration,
        config: TrackerConfig = TrackerConfig(),
        layout_mm: np.ndarray | None = None,
    ):
        self.calib = calibration
        self.cfg = config
        self.layout_mm = dome_markers() if layout_mm is None else np.asarray(layout_mm, np.float64)
        self.n = len(self.layout_mm)
        c = calibration
        # Sensor -> rectified-left: X_rect = A X_s + b.
        self._a = c.r_sensor_rect.T
        self._b = -self._a @ c.t_sensor_left
        self._p1, self._p2 = c.p1, c.p2
        scale = c.image_hw[1] / 640.0
        self._epi_tol = self.cfg.epipolar_tol_px_at_640 * scale
        self.reference_mm: np.ndarray | None = None
        self._ref_area: dict[str, np.ndarray] | None = None  # per-marker blob area at tare, px
        self._last = None  # last tracked positions (N, 3), NaN where lost
        # Per-marker gate from the nominal layout's neighbour spacing in the left image (px).
        d2 = ((self.layout_mm[:, None, :] - self.layout_mm[None, :, :]) ** 2).sum(-1)
        np.fill_diagonal(d2, np.inf)
        self._neighbours = np.argsort(d2, axis=1)[:, : self.cfg.n_neighbours]  # (N, K) on the dome
        uv_l, _ = self._project_rect(self.layout_mm)
        self._gate = self.cfg.gate_fraction * _nearest_neighbour_distance(uv_l)
        # Search window per image: the nominal markers' bounding box (raw pixels) plus a margin for
        # gel motion and dot size.
        h, w = c.image_hw
        margin = 0.06 * w
        self._roi = {}
        for side, (k, d, r_cs, t_cs) in {
            "left": (c.k_left, c.d_left, c.r_sensor_left.T, -c.r_sensor_left.T @ c.t_sensor_left),
            "right": (c.k_right, c.d_right, c.r @ c.r_sensor_left.T, c.t - c.r @ c.r_sensor_left.T @ c.t_sensor_left),
        }.items():
            uv, _ = cv2.projectPoints(self.layout_mm.reshape(-1, 1, 3), cv2.Rodrigues(r_cs)[0], t_cs, k, d)
            uv = uv.reshape(-1, 2)
            lo = np.floor(uv.min(axis=0) - margin)
            hi = np.ceil(uv.max(axis=0) + margin)
            self._roi[side] = (int(max(lo[0], 0)), int(max(lo[1], 0)), int(min(hi[0], w)), int(min(hi[1], h)))

    # ---- geometry ------------------------------------------------------------------------------

    def _project_rect(self, pts_mm: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Rectified pixel coordinates of sensor-frame points in the left and right images."""
        x = pts_mm @ self._a.T + self._b
        xh = np.concatenate([x, np.ones((len(x), 1))], axis=1)
        pl = xh @ self._p1.T
        pr = xh @ self._p2.T
        return pl[:, :2] / pl[:, 2:3], pr[:, :2] / pr[:, 2:3]

    def _rectify(self, uv: np.ndarray, side: str) -> np.ndarray:
        if len(uv) == 0:
            return np.zeros((0, 2))
        c = self.calib
        k, d, r, p = (c.k_left, c.d_left, c.r1, c.p1) if side == "left" else (c.k_right, c.d_right, c.r2, c.p2)
        return cv2.undistortPoints(uv.reshape(-1, 1, 2).astype(np.float64), k, d, R=r, P=p).reshape(-1, 2)

    def _triangulate(self, uv_l: np.ndarray, uv_r: np.ndarray) -> np.ndarray:
        """Rectified pairs -> sensor-frame points (mm). In rectified images the pair differs only in
        u, so the point follows from (u_l, v, u_l - u_r) through stereoRectify's Q matrix
        (``cv2.perspectiveTransform``; cv2.triangulatePoints does a per-point SVD, ~50x slower)."""
        uvd = np.stack([uv_l[:, 0], 0.5 * (uv_l[:, 1] + uv_r[:, 1]), uv_l[:, 0] - uv_r[:, 0]], axis=1)
        x_rect = cv2.perspectiveTransform(uvd.reshape(-1, 1, 3), self.calib.q).reshape(-1, 3)
        return x_rect @ self.calib.r_sensor_rect.T + self.calib.t_sensor_left

    # ---- per frame -----------------------------------------------------------------------------

    def _check_images(self, left: np.ndarray, right: np.ndarray):
        for side, img in (("left", left), ("right", right)):
            if img is None:
                raise ValueError(f"{self.calib.sensor_id}: no {side} image (camera stopped delivering frames?)")
            if tuple(img.shape[:2]) != self.calib.image_hw:
                raise ValueError(
                    f"{self.calib.sensor_id}: {side} image is {img.shape[1]}x{img.shape[0]} px but the stereo "
                    f"calibration is for {self.calib.image_hw[1]}x{self.calib.image_hw[0]} px"
                )

    def _match(self, pred_mm: np.ndarray, left: np.ndarray, right: np.ndarray, base_mm: np.ndarray):
        """Markers (N, 3) mm (NaN where not matched) and their blob areas per side (px).

        ``pred_mm``: predicted positions (NaN: no prediction); ``base_mm``: the undeformed positions
        used to propagate displacements. A first pass matches every predicted marker; later passes
        predict each still-unmatched marker from the displacement of its matched neighbours and try
        again with the detections nobody claimed, so a fast press that moved the markers under the
        contact further than a gate is recovered from the outside in."""
        raw_l, area_l = detect_markers(left, self.cfg.detector, self._roi["left"], return_area=True)
        raw_r, area_r = detect_markers(right, self.cfg.detector, self._roi["right"], return_area=True)
        det_l, det_r = self._rectify(raw_l, "left"), self._rectify(raw_r, "right")
        out = np.full((self.n, 3), np.nan)
        areas = {"left": np.full(self.n, np.nan), "right": np.full(self.n, np.nan)}
        if len(det_l) < 2 or len(det_r) < 2:
            return out, areas
        free_l = np.ones(len(det_l), bool)
        free_r = np.ones(len(det_r), bool)
        pred = pred_mm
        for _ in range(self.cfg.propagation_passes + 1):
            idx = np.nonzero(np.isfinite(pred).all(axis=1) & ~np.isfinite(out).all(axis=1))[0]
            if len(idx) == 0:
                break
            n_new = self._assign(idx, pred[idx], det_l, det_r, area_l, area_r, free_l, free_r, out, areas)
            if n_new == 0 or np.isfinite(out).all():
                break
            # Next prediction for the unmatched: base + mean displacement of matched neighbours.
            mean, cnt = self._neighbour_mean(out - base_mm)
            pred = np.where((cnt >= 2)[:, None], base_mm + mean, np.nan)
        # Gel is continuous: a marker whose displacement disagrees grossly with the mean of its
        # matched neighbours took another marker's dot (possible only after a jump larger than the
        # gates in one frame). Mask it rather than report a wrong point. (Mean, not median: one bad
        # neighbour moves the mean by 1/K of its error, far below the threshold, and np.nanmedian
        # costs ~1 ms here.)
        disp = out - base_mm
        mean, cnt = self._neighbour_mean(disp)
        bad = (cnt >= 3) & (np.linalg.norm(disp - mean, axis=1) > self.cfg.consistency_mm)
        out[bad] = np.nan
        for side in areas:
            areas[side][bad] = np.nan
        return out, areas

    def _neighbour_mean(self, disp: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Mean displacement (N, 3) over each marker's matched neighbours, and their count (N,)."""
        nb = disp[self._neighbours]  # (N, K, 3)
        ok = np.isfinite(nb[..., 0])
        cnt = ok.sum(axis=1)
        total = np.where(ok[..., None], nb, 0.0).sum(axis=1)
        return total / np.maximum(cnt, 1)[:, None], cnt

    def _assign(self, idx, pred, det_l, det_r, area_l, area_r, free_l, free_r, out, areas) -> int:
        pl, pr = self._project_rect(pred)
        gate = self._gate[idx]
        # Detections claimed in an earlier pass are moved out of reach.
        dl = np.where(free_l[:, None], det_l, 1e9)
        dr = np.where(free_r[:, None], det_r, 1e9)
        jl, good_l = _gated_nearest(pl, dl, gate, self.cfg.ratio)
        jr, good_r = _gated_nearest(pr, dr, gate, self.cfg.ratio)
        good = good_l & good_r
        good &= np.abs(det_l[jl, 1] - det_r[jr, 1]) <= self._epi_tol
        if self._ref_area is not None:
            lo, hi = self.cfg.area_ratio_range
            ratios = []
            for ref_area, area, j in ((self._ref_area["left"], area_l, jl), (self._ref_area["right"], area_r, jr)):
                ratio = area[j] / ref_area[idx]
                good &= (ratio >= lo) & (ratio <= hi)
                ratios.append(ratio)
            # Both cameras see a dot grow or shrink alike (same depth); a dot partly covered in one
            # image only (smudge, glare) changes the left/right balance.
            lr = ratios[0] / ratios[1]
            good &= (lr >= 1.0 / self.cfg.lr_area_tolerance) & (lr <= self.cfg.lr_area_tolerance)
        # A detection claimed by two markers is ambiguous for both.
        good &= _unique(jl, good) & _unique(jr, good)
        if good.any():
            sel = idx[good]
            out[sel] = self._triangulate(det_l[jl[good]], det_r[jr[good]])
            areas["left"][sel] = area_l[jl[good]]
            areas["right"][sel] = area_r[jr[good]]
            free_l[jl[good]] = False
            free_r[jr[good]] = False
        return int(good.sum())

    def tare(self, left: np.ndarray, right: np.ndarray) -> np.ndarray:
        """Capture the reference cloud P_i(0) from an unloaded frame; returns it (N, 3) mm.

        Raises ``RuntimeError`` when fewer than ``min_tare_fraction`` of the markers are found (gel
        touched during tare, wrong lighting, or a calibration file that does not fit these cameras)."""
        self._check_images(left, right)
        self._ref_area = None
        ref, areas = self._match(self.layout_mm, left, right, self.layout_mm)
        n_found = int(np.isfinite(ref).all(axis=1).sum())
        if n_found < self.cfg.min_tare_fraction * self.n:
            raise RuntimeError(
                f"BioTip {self.calib.sensor_id!r}: tare found only {n_found} of {self.n} markers "
                f"(need {math.ceil(self.cfg.min_tare_fraction * self.n)}). Is the gel untouched and lit, "
                "and is the stereo calibration file the one of this sensor?"
            )
        self.reference_mm = ref
        self._ref_area = areas
        # Base for displacement propagation: the reference, nominal layout where tare missed a marker.
        self._base = np.where(np.isfinite(ref), ref, self.layout_mm)
        self._ref_valid = np.isfinite(ref).all(axis=1)
        self._last = ref.copy()
        return ref

    def process(self, left: np.ndarray, right: np.ndarray) -> StereoFrame:
        """Track the markers in one stereo pair and read force/CoP (eqs. 1-4)."""
        if self.reference_mm is None:
            raise RuntimeError(f"BioTip {self.calib.sensor_id!r}: call tare() before process()")
        self._check_images(left, right)
        # Prediction: last tracked position. Lost markers are not predicted at their reference (a
        # pressed neighbour may sit there now); _match predicts them from their tracked neighbours.
        # With almost everything lost (e.g. after a camera dropout) start again from the reference.
        pred = self._last
        if np.isfinite(pred).all(axis=1).sum() < 0.2 * self.n:
            pred = self.reference_mm
        markers, _ = self._match(pred, left, right, self._base)
        markers[~self._ref_valid] = np.nan  # no P_i(0): eq. (1) is undefined for this marker
        self._last = markers
        kw = {} if self.cfg.press_threshold_mm is None else {"threshold_mm": self.cfg.press_threshold_mm}
        reading = read_markers(markers, self.reference_mm, force_gain_n_per_mm=self.calib.force_gain_n_per_mm, **kw)
        healthy = reading.n_valid >= self.cfg.min_valid_fraction * self.n
        return StereoFrame(markers_mm=markers, reading=reading, healthy=healthy)

    def lost_frame(self) -> StereoFrame:
        """What a sensor whose cameras delivered nothing reports: all markers lost, unhealthy."""
        markers = np.full((self.n, 3), np.nan)
        ref = self.reference_mm if self.reference_mm is not None else self.layout_mm
        return StereoFrame(markers_mm=markers, reading=read_markers(markers, ref), healthy=False)


def _nearest_neighbour_distance(uv: np.ndarray) -> np.ndarray:
    d2 = ((uv[:, None, :] - uv[None, :, :]) ** 2).sum(-1)
    np.fill_diagonal(d2, np.inf)
    return np.sqrt(d2.min(axis=1))


def _gated_nearest(pred: np.ndarray, det: np.ndarray, gate: np.ndarray, ratio: float):
    """Nearest detection per prediction; good where within the gate and unambiguous (ratio test)."""
    # |p - d|^2 via one matrix product: the (M, N) table for ~415 x 415 costs ~0.3 ms.
    pred = pred.astype(np.float32)
    det = det.astype(np.float32)
    d2 = (pred * pred).sum(1)[:, None] + (det * det).sum(1)[None, :] - 2.0 * pred @ det.T
    rows = np.arange(len(pred))
    j = np.argmin(d2, axis=1)
    best = np.sqrt(np.maximum(d2[rows, j], 0.0))
    d2[rows, j] = np.inf
    second = np.sqrt(np.maximum(d2.min(axis=1), 0.0))
    good = (best <= gate) & (second >= ratio * best) & (second > gate * 0.5)
    return j, good


def _unique(j: np.ndarray, good: np.ndarray) -> np.ndarray:
    counts = np.bincount(j[good], minlength=int(j.max()) + 1 if len(j) else 0)
    return counts[j] <= 1


def split_side_by_side(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Split one side-by-side stereo frame (H, 2W, C) into (left, right), each (H, W, C)."""
    if frame.ndim < 2 or frame.shape[1] % 2:
        raise ValueError(f"a side-by-side stereo frame needs an even width, got shape {frame.shape}")
    w = frame.shape[1] // 2
    return frame[:, :w], frame[:, w:]


__all__ = [
    "BioTipTracker",
    "DetectorConfig",
    "StereoCalibration",
    "StereoCalibrationError",
    "StereoFrame",
    "TrackerConfig",
    "detect_markers",
    "split_side_by_side",
    "N_MARKERS",
]
