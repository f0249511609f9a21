"""Real BioTip stereo pipeline, tested on images rendered from known marker clouds through known
cameras (the simulator's renderer): points, force and CoP must come back.

Tolerances (paper resolution 640x480), a little above what is measured (the rendering is deterministic):
ideal cameras 0.018 mm max marker error, force 0.19 %, CoP 0.049 mm; with lens distortion and rotated
cameras 0.017 mm, 0.46 %, 0.069 mm; with sensor noise of 8 grey levels 0.037 mm, 0.77 %, 0.106 mm
(requirement 0.1 mm; eq. 4 averages the *pressed* markers, and markers whose displacement sits at the
0.05 mm press threshold can flip in or out of that set, which is what moves the CoP)."""

import json

import numpy as np
import pytest

from lerobot_dextac.features import PAPER_IMAGE_HW
from lerobot_dextac.tactile.biotip import N_MARKERS, dome_markers, read_markers
from lerobot_dextac.tactile.render import StereoRig, render_stereo
from lerobot_dextac.tactile.stereo import (
    BioTipTracker,
    StereoCalibration,
    StereoCalibrationError,
    detect_markers,
    split_side_by_side,
)
from lerobot_dextac.tactile.synthetic import press_cloud

REF = dome_markers()
HW = PAPER_IMAGE_HW
DISTORTED = StereoRig(
    dist_coeffs=(-0.15, 0.03, 0.001, -0.0015, 0.0), left_rvec=(0.02, -0.03, 0.01), right_rvec=(-0.01, 0.02, 0.0)
)


def _press_sequence(n_frames=8, depth=1.5, contact=(1.5, -1.0), shear=(0.3, 0.0)):
    for k in range(1, n_frames + 1):
        f = k / n_frames
        yield press_cloud(REF, contact, depth * f, 2.5, (shear[0] * f, shear[1] * f))


def _track(rig, noise=0.0, corrupt=None, seed=1):
    tracker = BioTipTracker(StereoCalibration.from_rig(rig, HW))
    rng = np.random.default_rng(seed)
    tracker.tare(*render_stereo(REF, rig, HW, noise_std=noise, rng=rng))
    for truth in _press_sequence():
        left, right = render_stereo(truth, rig, HW, noise_std=noise, rng=rng)
        if corrupt is not None:
            left, right = corrupt(left.copy(), right.copy())
        frame = tracker.process(left, right)
    return tracker, frame, truth


def _errors(frame, truth):
    return np.linalg.norm(frame.markers_mm - truth, axis=1)


@pytest.mark.parametrize("rig,force_rel,cop_mm", [(StereoRig.default(), 0.0025, 0.06), (DISTORTED, 0.006, 0.085)],
                         ids=["ideal", "distorted_rotated"])
def test_recovers_points_force_and_cop(rig, force_rel, cop_mm):
    tracker, frame, truth = _track(rig)
    np.testing.assert_array_less(np.linalg.norm(tracker.reference_mm - REF, axis=1), 0.05)
    err = _errors(frame, truth)
    assert frame.reading.n_valid == N_MARKERS and frame.healthy
    assert np.nanmax(err) < 0.025, np.nanmax(err)
    true = read_markers(truth, REF)
    assert true.force_n > 1.0  # a real press, not a trivial zero
    assert abs(frame.force_n - true.force_n) < force_rel * true.force_n
    assert np.linalg.norm(frame.cop_mm - true.cop_mm) < cop_mm


def test_noise_degrades_gracefully():
    _, frame, truth = _track(StereoRig.default(), noise=8.0)
    err = _errors(frame, truth)
    assert frame.reading.n_valid >= 0.98 * N_MARKERS
    assert np.nanmax(err) < 0.05 and np.sqrt(np.nanmean(err**2)) < 0.015
    true = read_markers(truth, REF)
    assert abs(frame.force_n - true.force_n) < 0.01 * true.force_n


def _cover(box):
    def corrupt(left, right):
        x0, y0, x1, y1 = box
        left[y0:y1, x0:x1] = (120, 110, 100)  # a smudge / dead patch of the left image
        return left, right

    return corrupt


def test_partial_occlusion_masks_markers_not_invents_them():
    box = (200, 40, 330, 200)  # away from the press (the press is at +x, -y: right/top of the dome)
    tracker, frame, truth = _track(StereoRig.default(), corrupt=_cover(box))
    rig = StereoRig.default()
    uv = rig.project(truth, "left", HW)
    covered = (uv[:, 0] > box[0]) & (uv[:, 0] < box[2] - 1) & (uv[:, 1] > box[1]) & (uv[:, 1] < box[3] - 1)
    assert covered.sum() > 30
    lost = ~np.isfinite(frame.markers_mm).all(axis=1)
    assert lost[covered].all()  # nothing invented under the patch
    err = _errors(frame, truth)
    assert np.nanmax(err) < 0.05  # what is reported is right
    assert frame.healthy and frame.reading.n_valid > 0.8 * N_MARKERS
    true = read_markers(truth, REF)
    assert abs(frame.force_n - true.force_n) < 0.05 * true.force_n


def test_mostly_lost_sensor_reports_unhealthy():
    _, frame, truth = _track(StereoRig.default(), corrupt=_cover((0, 0, 470, 480)))
    assert not frame.healthy
    assert frame.reading.n_valid < 0.5 * N_MARKERS
    assert np.nanmax(_errors(frame, truth)) < 0.1


def test_lost_markers_stay_lost_and_come_back():
    rig = StereoRig.default()
    tracker = BioTipTracker(StereoCalibration.from_rig(rig, HW))
    tracker.tare(*render_stereo(REF, rig, HW))
    gone = REF.copy()
    gone[50:80] = np.nan  # not drawn: e.g. a dot worn off the gel
    frame = tracker.process(*render_stereo(gone, rig, HW))
    assert not np.isfinite(frame.markers_mm[50:80]).any()
    assert np.isfinite(frame.markers_mm[80:]).all()
    frame = tracker.process(*render_stereo(REF, rig, HW))
    assert np.isfinite(frame.markers_mm).all()
    assert np.nanmax(_errors(frame, REF)) < 0.05


def test_tare_with_wrong_calibration_fails_clearly():
    rig = StereoRig.default()
    other = StereoRig(baseline_mm=4.0, camera_z_mm=-6.5)  # another sensor's cameras
    tracker = BioTipTracker(StereoCalibration.from_rig(other, HW, sensor_id="biotip-B"))
    with pytest.raises(RuntimeError, match=r"biotip-B.*tare found only \d+ of 415"):
        tracker.tare(*render_stereo(REF, rig, HW))


def test_process_checks_images():
    tracker = BioTipTracker(StereoCalibration.from_rig(StereoRig.default(), HW, sensor_id="thumb-01"))
    left, right = render_stereo(REF, hw=HW)
    with pytest.raises(RuntimeError, match="tare"):
        tracker.process(left, right)
    tracker.tare(left, right)
    message = "thumb-01: right image is 128x96 px but the stereo calibration is for 640x480"
    with pytest.raises(ValueError, match=message):
        tracker.process(left, render_stereo(REF)[1])
    with pytest.raises(ValueError, match="no left image"):
        tracker.process(None, right)
    lost = tracker.lost_frame()
    assert not lost.healthy and not np.isfinite(lost.markers_mm).any()


def test_calibration_file_roundtrip_and_bad_files(tmp_path):
    cal = StereoCalibration.from_rig(DISTORTED, HW, sensor_id="index-07")
    path = cal.save(tmp_path / "biotip" / "index-07.json")
    back = StereoCalibration.load(path, expected_sensor_id="index-07")
    for name in ("k_left", "d_left", "k_right", "d_right", "r", "t", "r_sensor_left", "t_sensor_left", "p1", "p2", "q"):
        np.testing.assert_allclose(getattr(back, name), getattr(cal, name), atol=1e-12)
    assert back.image_hw == HW

    with pytest.raises(StereoCalibrationError, match="is for sensor 'index-07'.*configured as 'thumb-01'"):
        StereoCalibration.load(path, expected_sensor_id="thumb-01")
    with pytest.raises(StereoCalibrationError, match="not found.*calibrate-biotip --sensor_id=missing`"):
        StereoCalibration.load(tmp_path / "missing.json")
    text = path.read_text()
    (tmp_path / "trunc.json").write_text(text[: len(text) // 2])
    with pytest.raises(StereoCalibrationError, match="trunc.json.*corrupted"):
        StereoCalibration.load(tmp_path / "trunc.json")
    data = json.loads(text)
    data["t_mm"][0] = -60.0  # edited by hand
    (tmp_path / "edited.json").write_text(json.dumps(data))
    with pytest.raises(StereoCalibrationError, match="checksum"):
        StereoCalibration.load(tmp_path / "edited.json")
    (tmp_path / "other.json").write_text(json.dumps({"format": "something-else"}))
    with pytest.raises(StereoCalibrationError, match="format 'something-else'"):
        StereoCalibration.load(tmp_path / "other.json")


def test_calibration_validation_names_the_problem():
    cal = StereoCalibration.from_rig(StereoRig.default(), HW)
    kw = dict(
        sensor_id="x",
        image_hw=HW,
        k_left=cal.k_left,
        d_left=cal.d_left,
        k_right=cal.k_right,
        d_right=cal.d_right,
        r=cal.r,
        t=cal.t,
        r_sensor_left=cal.r_sensor_left,
        t_sensor_left=cal.t_sensor_left,
    )
    with pytest.raises(StereoCalibrationError, match="baseline"):
        StereoCalibration(**{**kw, "t": cal.t / 1000.0})  # metres instead of mm
    with pytest.raises(StereoCalibrationError, match="r is not a rotation"):
        StereoCalibration(**{**kw, "r": cal.r * 2})
    with pytest.raises(StereoCalibrationError, match="k_left contains NaN"):
        StereoCalibration(**{**kw, "k_left": np.full((3, 3), np.nan)})


def test_detector_finds_every_dot_subpixel():
    rig = StereoRig.default()
    left, _ = render_stereo(REF, rig, HW)
    found = detect_markers(left)
    uv = rig.project(REF, "left", HW)
    assert len(found) == N_MARKERS
    d = np.sqrt(((uv[:, None, :] - found[None, :, :]) ** 2).sum(-1)).min(axis=1)
    assert d.max() < 0.1  # px


def test_side_by_side_split():
    left, right = render_stereo(REF, hw=HW)
    sbs = np.concatenate([left, right], axis=1)
    a, b = split_side_by_side(sbs)
    assert np.array_equal(a, left) and np.array_equal(b, right)
    with pytest.raises(ValueError, match="even width"):
        split_side_by_side(sbs[:, :-1])


def test_sudden_press_in_one_frame_is_recovered_from_the_neighbours():
    """A 2 mm indentation between two frames moves the central markers further than the gates;
    displacement propagation from the surrounding markers must still find all of them."""
    rig = StereoRig.default()
    tracker = BioTipTracker(StereoCalibration.from_rig(rig, HW))
    tracker.tare(*render_stereo(REF, rig, HW))
    truth = press_cloud(REF, (1.0, 0.5), 2.0, 2.5, (0.5, 0.3))
    frame = tracker.process(*render_stereo(truth, rig, HW))
    assert frame.reading.n_valid == N_MARKERS
    assert np.nanmax(_errors(frame, truth)) < 0.05
    true = read_markers(truth, REF)
    # 0.2 % published for this case (docs/real_hand.md, "Accuracy"; 0.21 % measured): a 3x margin.
    assert abs(frame.force_n - true.force_n) < 0.006 * true.force_n


def test_extreme_jump_masks_rather_than_invents():
    """Beyond what propagation can follow in one frame, markers are lost, never mismatched; they
    come back on the next frames."""
    rig = StereoRig.default()
    tracker = BioTipTracker(StereoCalibration.from_rig(rig, HW))
    tracker.tare(*render_stereo(REF, rig, HW))
    truth = press_cloud(REF, (1.0, 0.5), 2.5, 2.5, (0.8, 0.0))
    images = render_stereo(truth, rig, HW)
    frame = tracker.process(*images)
    assert np.nanmax(_errors(frame, truth)) < 0.05  # whatever is reported is right
    for _ in range(3):
        frame = tracker.process(*images)
    assert np.nanmax(_errors(frame, truth)) < 0.05
    assert frame.reading.n_valid >= N_MARKERS - 15
