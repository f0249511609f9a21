"""Checkerboard stereo calibration (``lerobot-dextac-calibrate-biotip``) on boards rendered through
known, distorted cameras: the cameras must come back, and a tracker using the estimated calibration
must still recover rendered marker clouds."""

import cv2
import numpy as np
import pytest

from lerobot_dextac.scripts.calibrate_biotip import CalibrateBiotipConfig, main
from lerobot_dextac.tactile.biotip import dome_markers
from lerobot_dextac.tactile.calibration import calibrate_stereo, design_sensor_pose
from lerobot_dextac.tactile.render import StereoRig, render_stereo
from lerobot_dextac.tactile.stereo import BioTipTracker, StereoCalibration
from lerobot_dextac.tactile.synthetic import checkerboard_rays, press_cloud, render_checkerboard

HW = (240, 320)
RIG = StereoRig(dist_coeffs=(-0.12, 0.02, 0.0005, -0.0008, 0.0))
PATTERN, SQUARE = (7, 5), 1.5


@pytest.fixture(scope="module")
def views():
    k, d = RIG.camera_matrix(HW), np.array(RIG.dist_coeffs)
    rays = checkerboard_rays(k, d, HW)
    r, t = RIG.stereo_extrinsics()
    rng = np.random.default_rng(0)
    pairs = []
    for _ in range(14):
        ang = np.radians(rng.uniform(-30, 30, 3)) * np.array([1, 1, 0.3])
        rb, _ = cv2.Rodrigues(ang)
        centre = np.array([rng.uniform(-9, 9), rng.uniform(-7, 7), rng.uniform(11, 18)])
        tl = centre - rb @ np.array([4.5, 3.0, 0.0])  # board centre placed at `centre`
        left = render_checkerboard(rays, HW, cv2.Rodrigues(rb)[0], tl, PATTERN, SQUARE, rng)
        right = render_checkerboard(rays, HW, cv2.Rodrigues(r @ rb)[0], r @ tl + t, PATTERN, SQUARE, rng)
        pairs.append((left, right))
    return pairs


def test_cli_calibrates_and_saves_next_to_lerobot_calibration(views, tmp_path, capsys):
    img_dir = tmp_path / "views"
    img_dir.mkdir()
    for i, (left, right) in enumerate(views):
        cv2.imwrite(str(img_dir / f"left_{i:02d}.png"), left)
        cv2.imwrite(str(img_dir / f"right_{i:02d}.png"), right)
    rc = main(["--sensor_id=biotip-thumb", f"--images={img_dir}", f"--calibration_dir={tmp_path / 'cal'}",
               "--pattern=7x5", "--square_mm=1.5"])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert "RMS reprojection error" in out and "saved" in out
    path = tmp_path / "cal" / "biotip" / "biotip-thumb.json"
    cal = StereoCalibration.load(path, expected_sensor_id="biotip-thumb")
    assert cal.rms_reprojection_px < 0.3

    true = StereoCalibration.from_rig(RIG, HW)
    np.testing.assert_allclose(cal.k_left, true.k_left, rtol=0.01, atol=1.0)
    np.testing.assert_allclose(cal.k_right, true.k_right, rtol=0.01, atol=1.0)
    assert abs(np.linalg.norm(cal.t) - RIG.baseline_mm) < 0.1  # mm (1.7 %; 0.002 mm at 640x480)
    assert np.degrees(np.linalg.norm(cv2.Rodrigues(cal.r @ true.r.T)[0])) < 0.2
    assert abs(cal.d_left[0] - RIG.dist_coeffs[0]) < 0.02

    # The estimated calibration works for tracking. At this half resolution the points come back within
    # 0.15 mm (the periphery carries the distortion-fit error; 0.035 mm at 640x480 with the same
    # procedure, see docs/real_hand.md), displacements, which force and CoP use, within 0.05 mm.
    ref = dome_markers()
    tracker = BioTipTracker(cal)
    p0 = tracker.tare(*render_stereo(ref, RIG, HW))
    assert np.isfinite(p0).all(axis=1).sum() >= 0.95 * len(ref)
    for k in range(1, 6):
        truth = press_cloud(ref, (1.0, 0.0), 1.5 * k / 5, 2.5)
        frame = tracker.process(*render_stereo(truth, RIG, HW))
    err = np.linalg.norm(frame.markers_mm - truth, axis=1)
    assert np.nanmax(err) < 0.15 and np.nanmedian(err) < 0.03
    disp_err = np.linalg.norm((frame.markers_mm - p0) - (truth - ref), axis=1)
    assert np.nanmax(disp_err) < 0.05


def test_design_sensor_pose_matches_the_rig():
    true = StereoCalibration.from_rig(RIG, HW)
    r_sl, t_sl = design_sensor_pose(true.r, true.t, RIG.camera_z_mm)
    np.testing.assert_allclose(r_sl, true.r_sensor_left, atol=1e-12)
    np.testing.assert_allclose(t_sl, true.t_sensor_left, atol=1e-12)


def test_too_few_views_is_a_clear_error(views, tmp_path, capsys):
    blank = [(np.full(HW, 128, np.uint8), np.full(HW, 128, np.uint8))] * 3 + views[:2]
    with pytest.raises(ValueError, match=r"found in both images of only 2 of 5 pairs; need at least 6"):
        calibrate_stereo(blank, PATTERN, SQUARE, "x")
    empty = tmp_path / "empty"
    empty.mkdir()
    rc = main(["--sensor_id=x", f"--images={empty}", f"--calibration_dir={tmp_path}"])
    assert rc == 1 and "no left_*.png / right_*.png pairs" in capsys.readouterr().err
    with pytest.raises(SystemExit, match=r"--pattern must be COLSxROWS of inner corners, e.g. 7x5, got '7by5'"):
        main(["--sensor_id=x", f"--images={empty}", "--pattern=7by5"])


def test_cli_flags_and_their_checks(tmp_path):
    """draccus flags; the one-source rule (argparse's mutually exclusive group) and every value check exit
    with a message naming the bad value."""
    from lerobot_dextac.scripts._args import parse_cli

    cfg = parse_cli(CalibrateBiotipConfig, ["--sensor_id=t", "--left=/dev/video2", "--right=3", "--pattern=9X6",
                                            "--square_mm=2", "--force_gain_n_per_mm=0.5"], "p")
    assert (cfg.left, cfg.right, cfg.corners, cfg.square_mm, cfg.force_gain_n_per_mm) == ("/dev/video2", "3", (9, 6),
                                                                                          2.0, 0.5)
    assert parse_cli(CalibrateBiotipConfig, ["--sensor_id=t", f"--images={tmp_path}"], "p").images == tmp_path
    assert parse_cli(CalibrateBiotipConfig, ["--sensor_id=t", "--side_by_side=0"], "p").side_by_side == "0"
    prog = "lerobot-dextac-calibrate-biotip"
    for argv, message in [
        ([], "`sensor_id`"),
        (["--sensor_id=t"], "exactly one source .* got none"),
        (["--sensor_id=t", "--left=0", "--right=1", "--images=d"], "exactly one source .* got --left, --images"),
        (["--sensor_id=t", "--left=0"], "--left=0 needs --right"),
        (["--sensor_id=t", "--side_by_side=0", "--right=1"], "--right=1 is only used with --left"),
        (["--sensor_id=t", "--side_by_side=0", "--pattern=2x5"], "at least 3x3 inner corners, got '2x5'"),
        (["--sensor_id=t", "--side_by_side=0", "--square_mm=0"], "--square_mm must be > 0, got 0.0"),
        (["--sensor_id=t", "--side_by_side=0", "--views=0"], "--views must be >= 1, got 0"),
        (["--sensor_id=t", "--side_by_side=0", "--timeout_s=-1"], "--timeout_s must be > 0, got -1.0"),
        (["--sensor_id=t", "--side_by_side=0", "--fps=fast"], "'fast'"),
    ]:
        with pytest.raises(SystemExit, match=rf"^{prog}: .*{message}"):
            main(argv)
