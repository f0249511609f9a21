"""``lerobot-dextac-calibrate-biotip``: checkerboard stereo calibration of one BioTip's camera pair.

Show a small printed checkerboard to the sensor's two inner cameras (before the gel cap is mounted,
or with a transparent cap), in 15-25 varied poses that together cover the whole field of view,
the image corners included. The result is written next to LeRobot's calibration files, at
``<calibration_dir>/biotip/<sensor_id>.json`` (the path the real backend reads), and the RMS
reprojection error is printed.

Sources: ``--left DEV --right DEV`` (two cameras), ``--side-by-side DEV`` (one stereo device whose
frame is left|right), or ``--images DIR`` with ``left_*.png`` / ``right_*.png`` pairs (offline).

Example::

    lerobot-dextac-calibrate-biotip --sensor-id biotip-thumb --left /dev/video2 --right /dev/video3 \\
        --pattern 7x5 --square-mm 1.5 --views 20
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path


def _pattern(text: str) -> tuple[int, int]:
    try:
        cols, rows = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"pattern must be COLSxROWS of inner corners, e.g. 7x5, got {text!r}"
        ) from None
    if cols < 3 or rows < 3:
        raise argparse.ArgumentTypeError(f"pattern needs at least 3x3 inner corners, got {text!r}")
    return cols, rows


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="lerobot-dextac-calibrate-biotip",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    p.add_argument("--sensor-id", required=True, help="name of the physical BioTip, e.g. biotip-thumb")
    src = p.add_mutually_exclusive_group(required=True)
    src.add_argument("--left", help="left camera device (path or index); needs --right")
    src.add_argument("--side-by-side", help="one stereo device whose frame is left|right")
    src.add_argument("--images", type=Path, help="folder with left_*.png / right_*.png pairs")
    p.add_argument("--right", help="right camera device (path or index)")
    p.add_argument("--pattern", type=_pattern, default=(7, 5), help="inner corners COLSxROWS (default 7x5)")
    p.add_argument("--square-mm", type=float, default=1.5, help="checkerboard square size in mm (default 1.5)")
    p.add_argument("--views", type=int, default=20, help="views to capture from cameras (default 20)")
    p.add_argument("--width", type=int, default=640, help="camera image width per side, px (default 640)")
    p.add_argument("--height", type=int, default=480, help="camera image height, px (default 480)")
    p.add_argument("--fps", type=int, default=30)
    p.add_argument(
        "--min-move-px",
        type=float,
        default=25.0,
        help="a captured view must move the board this much from the previous one (default 25)",
    )
    p.add_argument("--timeout-s", type=float, default=300.0, help="give up capturing after this long")
    p.add_argument(
        "--camera-z-mm",
        type=float,
        default=-8.0,
        help="design height of the optical centres on the dome axis, mm below the sphere centre",
    )
    p.add_argument(
        "--force-gain-n-per-mm",
        type=float,
        default=None,
        help="sensor force gain (eq. 3), N per mm; default the simulator's identified value",
    )
    p.add_argument(
        "--calibration-dir",
        type=Path,
        default=None,
        help="LeRobot calibration dir of the robot (default $HF_LEROBOT_CALIBRATION/robots/gex_dextac)",
    )
    p.add_argument(
        "--out", type=Path, default=None, help="output file (default <calibration-dir>/biotip/<sensor-id>.json)"
    )
    p.add_argument("--save-images", type=Path, default=None, help="also save the captured pairs here (PNG)")
    return p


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


def _capture(args):
    """Grab views from live cameras until enough distinct board poses are collected."""
    import cv2
    import numpy as np
    from lerobot.cameras.utils import make_cameras_from_configs

    from lerobot_dextac.robots.gex_dextac.real_backend import _opencv
    from lerobot_dextac.tactile.stereo import split_side_by_side

    hw = (args.height, args.width)
    if args.side_by_side is not None:
        cfgs = {"side_by_side": _opencv(args.side_by_side, (hw[0], 2 * hw[1]), args.fps)}
    else:
        cfgs = {"left": _opencv(args.left, hw, args.fps), "right": _opencv(args.right, hw, args.fps)}
    cams = make_cameras_from_configs(cfgs)
    for cam in cams.values():
        cam.connect()
    pairs, last = [], None
    flags = cv2.CALIB_CB_ADAPTIVE_THRESH | cv2.CALIB_CB_NORMALIZE_IMAGE | cv2.CALIB_CB_FAST_CHECK
    t_end = time.monotonic() + args.timeout_s
    try:
        while len(pairs) < args.views:
            if time.monotonic() > t_end:
                raise TimeoutError(f"captured only {len(pairs)} of {args.views} views in {args.timeout_s:.0f} s")
            if "side_by_side" in cams:
                left, right = split_side_by_side(cams["side_by_side"].async_read(timeout_ms=1000))
            else:
                left, right = cams["left"].async_read(timeout_ms=1000), cams["right"].async_read(timeout_ms=1000)
            found = []
            for img in (left, right):
                ok, corners = cv2.findChessboardCorners(
                    cv2.cvtColor(img, cv2.COLOR_RGB2GRAY), args.pattern, flags=flags
                )
                found.append(corners if ok else None)
            if found[0] is None or found[1] is None:
                continue
            centre = found[0].reshape(-1, 2).mean(axis=0)
            if last is not None and np.linalg.norm(centre - last) < args.min_move_px:
                continue
            last = centre
            pairs.append((left.copy(), right.copy()))
            print(f"view {len(pairs)}/{args.views} captured", flush=True)
    finally:
        for cam in cams.values():
            if cam.is_connected:
                cam.disconnect()
    return pairs


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if args.left is not None and args.right is None:
        parser.error("--left needs --right")
    if args.square_mm <= 0:
        parser.error(f"--square-mm must be > 0, got {args.square_mm}")

    import cv2

    from lerobot_dextac.tactile.biotip import FORCE_GAIN_N_PER_MM
    from lerobot_dextac.tactile.calibration import calibrate_stereo

    try:
        pairs = _load_pairs(args.images) if args.images is not None else _capture(args)
        if args.save_images is not None:
            args.save_images.mkdir(parents=True, exist_ok=True)
            for k, (left, right) in enumerate(pairs):
                cv2.imwrite(str(args.save_images / f"left_{k:03d}.png"), cv2.cvtColor(left, cv2.COLOR_RGB2BGR))
                cv2.imwrite(str(args.save_images / f"right_{k:03d}.png"), cv2.cvtColor(right, cv2.COLOR_RGB2BGR))
        gain = FORCE_GAIN_N_PER_MM if args.force_gain_n_per_mm is None else args.force_gain_n_per_mm
        calib, report = calibrate_stereo(pairs, args.pattern, args.square_mm, args.sensor_id, args.camera_z_mm, gain)
    except (ValueError, TimeoutError, ConnectionError, OSError, RuntimeError) as err:
        print(f"lerobot-dextac-calibrate-biotip: error: {err}", file=sys.stderr)
        return 1
    if args.out is not None:
        out = args.out
    else:
        if args.calibration_dir is not None:
            base = args.calibration_dir
        else:
            from lerobot.utils.constants import HF_LEROBOT_CALIBRATION, ROBOTS

            base = HF_LEROBOT_CALIBRATION / ROBOTS / "gex_dextac"
        out = base / "biotip" / f"{args.sensor_id}.json"
    calib.save(out)
    for line in report.lines():
        print(line)
    if report.rms_stereo_px > 1.0:
        print("warning: RMS reprojection error above 1 px: recapture with sharper, more varied views", file=sys.stderr)
    print(f"saved {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
