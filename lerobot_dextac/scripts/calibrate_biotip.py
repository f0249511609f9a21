"""``lerobot-dextac-calibrate-biotip``: checkerboard stereo calibration of one BioTip's camera pair.

Show a small printed checkerboard to the sensor's two inner cameras (before the gel cap is mounted,
or with a transparent cap), in 15-25 varied poses that together cover the whole field of view,
the image corners included. The result is written next to LeRobot's calibration files, at
``<calibration_dir>/biotip/<sensor_id>.json`` (the path the real backend reads), and the RMS
reprojection error is printed.

Sources, exactly one: ``--left=DEV --right=DEV`` (two cameras), ``--side_by_side=DEV`` (one stereo device
whose frame is left|right), or ``--images=DIR`` with ``left_*.png`` / ``right_*.png`` pairs (offline).

Example::

    lerobot-dextac-calibrate-biotip --sensor_id=biotip-thumb --left=/dev/video2 --right=/dev/video3 \\
        --pattern=7x5 --square_mm=1.5 --views=20
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path

from lerobot_dextac.scripts._args import parse_cli

PROG = "lerobot-dextac-calibrate-biotip"


def _pattern(text: str) -> tuple[int, int]:
    """``COLSxROWS`` inner corners, e.g. ``7x5``, as (cols, rows); a ValueError naming the text otherwise."""
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise ValueError(f"--pattern must be COLSxROWS of inner corners, e.g. 7x5, got {text!r}") from None
    if cols < 3 or rows < 3:
        raise ValueError(f"--pattern needs at least 3x3 inner corners, got {text!r}")
    return cols, rows


@dataclass
class CalibrateBiotipConfig:
    """Checkerboard stereo calibration of one BioTip's camera pair."""

    # Name of the physical BioTip, e.g. biotip-thumb: the calibration file's name, which the real backend looks up.
    sensor_id: str
    # Left camera device (path such as /dev/video2, or index), with --right; or give --side_by_side or --images.
    left: str | None = None
    # Right camera device (path or index), with --left.
    right: str | None = None
    # One stereo camera device whose frame is left|right side by side (instead of --left/--right).
    side_by_side: str | None = None
    # Folder with left_*.png / right_*.png pairs to calibrate from offline (instead of cameras).
    images: Path | None = None
    # Inner corners of the checkerboard, COLSxROWS (squares minus one per direction), e.g. 7x5.
    pattern: str = "7x5"
    # Side of one checkerboard square in mm, as printed (sets the scale of the calibration).
    square_mm: float = 1.5
    # Views (distinct board poses) to capture from the cameras; 15-25 that cover the field of view.
    views: int = 20
    # Camera image width per side in px.
    width: int = 640
    # Camera image height in px.
    height: int = 480
    # Camera frame rate in frames per second.
    fps: int = 30
    # Pixels the board must move (its corners' centre, left image) from the previous captured view to count.
    min_move_px: float = 25.0
    # Seconds to keep capturing before giving up with fewer than --views views.
    timeout_s: float = 300.0
    # Design height of the optical centres on the dome axis in mm (negative: below the sphere centre).
    camera_z_mm: float = -8.0
    # Sensor force gain (eq. 3) in N per mm of displacement (default: the simulator's identified value).
    force_gain_n_per_mm: float | None = None
    # LeRobot calibration folder of the robot (default: $HF_LEROBOT_CALIBRATION/robots/gex_dextac).
    calibration_dir: Path | None = None
    # Output file (default: <calibration_dir>/biotip/<sensor_id>.json, where the real backend reads it).
    out: Path | None = None
    # Also save the captured image pairs here as left_NNN.png / right_NNN.png (reusable with --images).
    save_images: Path | None = None

    def __post_init__(self) -> None:
        if not self.sensor_id:
            raise ValueError(f"--sensor_id must name the BioTip, e.g. biotip-thumb, got {self.sensor_id!r}")
        sources = {"--left": self.left, "--side_by_side": self.side_by_side, "--images": self.images}
        given = [name for name, value in sources.items() if value is not None]
        if len(given) != 1:
            raise ValueError(f"give exactly one source of --left (with --right), --side_by_side or --images; got "
                             f"{', '.join(given) if given else 'none'}")
        if self.left is not None and self.right is None:
            raise ValueError(f"--left={self.left} needs --right (the right camera device)")
        if self.right is not None and self.left is None:
            raise ValueError(f"--right={self.right} is only used with --left; {given[0]} was given")
        _pattern(self.pattern)
        if self.square_mm <= 0:
            raise ValueError(f"--square_mm must be > 0, got {self.square_mm}")
        for name in ("views", "width", "height", "fps"):
            if getattr(self, name) < 1:
                raise ValueError(f"--{name} must be >= 1, got {getattr(self, name)}")
        if self.min_move_px < 0:
            raise ValueError(f"--min_move_px must be >= 0, got {self.min_move_px}")
        if self.timeout_s <= 0:
            raise ValueError(f"--timeout_s must be > 0, got {self.timeout_s}")
        if self.force_gain_n_per_mm is not None and self.force_gain_n_per_mm <= 0:
            raise ValueError(f"--force_gain_n_per_mm must be > 0, got {self.force_gain_n_per_mm}")

    @property
    def corners(self) -> tuple[int, int]:
        """--pattern as (cols, rows) of inner corners, what OpenCV takes."""
        return _pattern(self.pattern)


def _load_pairs(folder: Path):
    import cv2

    if not folder.is_dir():
        raise ValueError(f"--images {str(folder)!r} is not a folder")
    lefts = sorted(folder.glob("left_*.png"))
    pairs = []
    for lp in lefts:
        rp = lp.with_name("right_" + lp.name[len("left_") :])
        if not rp.is_file():
            raise ValueError(f"{lp.name} has no partner {rp.name} in {str(folder)!r}")
        left, right = cv2.imread(str(lp)), cv2.imread(str(rp))
        if left is None or right is None:
            raise ValueError(f"cannot read {lp.name} / {rp.name} as images")
        pairs.append((cv2.cvtColor(left, cv2.COLOR_BGR2RGB), cv2.cvtColor(right, cv2.COLOR_BGR2RGB)))
    if not pairs:
        raise ValueError(f"no left_*.png / right_*.png pairs in {str(folder)!r}")
    return pairs


def _capture(cfg: CalibrateBiotipConfig):
    """Grab views from live cameras until enough distinct board poses are collected."""
    import cv2
    import numpy as np
    from lerobot.cameras.utils import make_cameras_from_configs

    from lerobot_dextac.robots.gex_dextac.real_backend import _opencv
    from lerobot_dextac.tactile.stereo import split_side_by_side

    hw = (cfg.height, cfg.width)
    if cfg.side_by_side is not None:
        cam_cfgs = {"side_by_side": _opencv(cfg.side_by_side, (hw[0], 2 * hw[1]), cfg.fps)}
    else:
        cam_cfgs = {"left": _opencv(cfg.left, hw, cfg.fps), "right": _opencv(cfg.right, hw, cfg.fps)}
    cams = make_cameras_from_configs(cam_cfgs)
    for cam in cams.values():
        cam.connect()
    pairs, last = [], None
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    t_end = time.monotonic() + cfg.timeout_s
    try:
        while len(pairs) < cfg.views:
            if time.monotonic() > t_end:
                raise TimeoutError(f"captured only {len(pairs)} of {cfg.views} views in {cfg.timeout_s:.0f} s")
            if "side_by_side" in cams:
                left, right = split_side_by_side(cams["side_by_side"].async_read(timeout_ms=1000))
            else:
                left, right = cams["left"].async_read(timeout_ms=1000), cams["right"].async_read(timeout_ms=1000)
            found = []
            for img in (left, right):
                ok, corners = cv2.findChessboardCorners(
                    cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), cfg.corners, flags=flags
                )
                found.append(corners if ok else None)
            if found[0] is None or found[1] is None:
                continue
            centre = found[0].reshape(-1, 2).mean(axis=0)
            if last is not None and np.linalg.norm(centre - last) < cfg.min_move_px:
                continue
            last = centre
            pairs.append((left.copy(), right.copy()))
            print(f"view {len(pairs)}/{cfg.views} captured", flush=True)
    finally:
        for cam in cams.values():
            if cam.is_connected:
                cam.disconnect()
    return pairs


def main(argv: list[str] | None = None) -> int:
    cfg = parse_cli(CalibrateBiotipConfig, argv, PROG)

    import cv2

    from lerobot_dextac.tactile.biotip import FORCE_GAIN_N_PER_MM
    from lerobot_dextac.tactile.calibration import calibrate_stereo

    try:
        pairs = _load_pairs(cfg.images) if cfg.images is not None else _capture(cfg)
        if cfg.save_images is not None:
            cfg.save_images.mkdir(parents=True, exist_ok=True)
            for k, (left, right) in enumerate(pairs):
                cv2.imwrite(str(cfg.save_images / f"left_{k:03d}.png"), cv2.cvtColor(left, cv2.COLOR_RGB2BGR))
                cv2.imwrite(str(cfg.save_images / f"right_{k:03d}.png"), cv2.cvtColor(right, cv2.COLOR_RGB2BGR))
        gain = FORCE_GAIN_N_PER_MM if cfg.force_gain_n_per_mm is None else cfg.force_gain_n_per_mm
        calib, report = calibrate_stereo(pairs, cfg.corners, cfg.square_mm, cfg.sensor_id, cfg.camera_z_mm, gain)
    except (ValueError, TimeoutError, ConnectionError, OSError, RuntimeError) as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 1
    if cfg.out is not None:
        out = cfg.out
    else:
        if cfg.calibration_dir is not None:
            base = cfg.calibration_dir
        else:
            from lerobot.utils.constants import HF_LEROBOT_CALIBRATION, ROBOTS

            base = HF_LEROBOT_CALIBRATION / ROBOTS / "gex_dextac"
        out = base / "biotip" / f"{cfg.sensor_id}.json"
    calib.save(out)
    for line in report.lines():
        print(line)
    if report.rms_stereo_px > 1.0:
        print("warning: RMS reprojection error above 1 px: recapture with sharper, more varied views", file=sys.stderr)
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
