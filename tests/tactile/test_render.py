"""Tactile image renderer: images look like a lit gel with dots, dots sit where the cameras project
the markers (sub-pixel), move when the gel is pressed, and lost/outside markers are not drawn."""


import cv2
import numpy as np
import pytest

from lerobot_dextac.features import DEFAULT_IMAGE_HW, PAPER_IMAGE_HW
from lerobot_dextac.tactile import render as render_mod
from lerobot_dextac.tactile.biotip import dome_markers
from lerobot_dextac.tactile.render import StereoRig, render_stereo
from lerobot_dextac.tactile.synthetic import press_cloud

REF = dome_markers()


def _darkness(img, rig, side, hw):
    bg = render_mod._gel_background(rig, side, hw).astype(np.float64)
    return (bg - img.astype(np.float64)).sum(axis=2)


def test_default_images_shape_and_content():
    left, right = render_stereo(REF)
    for img in (left, right):
        assert img.shape == (*DEFAULT_IMAGE_HW, 3) and img.dtype == np.uint8
        # Lit gel plus dark housing plus dots: a wide range of grey levels, not a flat image.
        assert img.std() > 20 and img.max() > 150 and img.min() < 60
    assert not np.array_equal(left, right)  # two viewpoints


def test_all_markers_visible_and_drawn_at_paper_resolution():
    rig = StereoRig.default()
    hw = PAPER_IMAGE_HW
    left, right = render_stereo(REF, rig, hw)
    for side, img in (("left", left), ("right", right)):
        uv = rig.project(REF, side, hw)
        assert np.isfinite(uv).all()
        assert (uv[:, 0] > 5).all() and (uv[:, 0] < hw[1] - 6).all()
        assert (uv[:, 1] > 5).all() and (uv[:, 1] < hw[0] - 6).all()
        dark = _darkness(img, rig, side, hw)
        # Every marker has a dark dot at its projection.
        at = dark[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
        assert (at > 150).all()


@pytest.mark.parametrize("hw", [PAPER_IMAGE_HW, (240, 320)])
def test_dot_centroids_are_subpixel_accurate(hw):
    """Intensity centroid of each dot == projected point, so a detector can reach < 0.1 mm.
    Markers are drawn one at a time so each centroid window holds one dot only."""
    rig = StereoRig.default()
    sub = REF[::7]
    uv = rig.project(sub, "left", hw)
    rad = int(np.ceil(4 * rig.dot_sigma_px(hw)))
    errs = []
    for p, (u, v) in zip(sub, uv, strict=False):
        dark = _darkness(render_stereo(p[None], rig, hw)[0], rig, "left", hw)
        x0, y0 = int(round(u)), int(round(v))
        patch = dark[y0 - rad : y0 + rad + 1, x0 - rad : x0 + rad + 1]
        yy, xx = np.mgrid[y0 - rad : y0 + rad + 1, x0 - rad : x0 + rad + 1]
        errs.append([(patch * xx).sum() / patch.sum() - u, (patch * yy).sum() / patch.sum() - v])
    errs = np.abs(np.array(errs))
    # Residual comes from the uint8 quantisation of the dots only.
    assert errs.max() < 0.05, errs.max()
    assert np.median(errs) < 0.02


def test_markers_move_when_pressed():
    rig = StereoRig.default()
    hw = PAPER_IMAGE_HW
    pressed = press_cloud(REF, contact_xy_mm=(1.0, 0.5), depth_mm=2.0, sigma_mm=2.0, shear_mm=(0.6, 0.4))
    l0, r0 = render_stereo(REF, rig, hw)
    l1, r1 = render_stereo(pressed, rig, hw)
    for side, a, b in (("left", l0, l1), ("right", r0, r1)):
        diff = np.abs(a.astype(int) - b.astype(int)).sum(axis=2)
        uv = rig.project(REF, side, hw)
        shift_px = np.linalg.norm(rig.project(pressed, side, hw) - uv, axis=1)
        moved = shift_px > 1.5
        far = np.linalg.norm(pressed - REF, axis=1) < 1e-4
        assert moved.sum() > 10 and far.sum() > 100
        at = diff[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
        assert (at[moved] > 30).mean() > 0.9  # the dot left its old place
        assert (at[far] < 3).mean() > 0.95  # untouched markers stay put
    # Pressed markers move inward (toward the cameras): the stereo disparity shrinks, and the
    # projections of pressed markers differ between the two clouds.
    d_ref = rig.project(REF, "left", hw)[:, 0] - rig.project(REF, "right", hw)[:, 0]
    d_pr = rig.project(pressed, "left", hw)[:, 0] - rig.project(pressed, "right", hw)[:, 0]
    moved = np.linalg.norm(pressed - REF, axis=1) > 0.2
    assert (d_pr[moved] > d_ref[moved]).all()  # closer to the cameras -> larger disparity


def test_deterministic_including_noise():
    a = render_stereo(REF, hw=(120, 160), noise_std=4.0)
    b = render_stereo(REF, hw=(120, 160), noise_std=4.0)
    assert all(np.array_equal(x, y) for x, y in zip(a, b, strict=False))
    c = render_stereo(REF, hw=(120, 160), noise_std=4.0, rng=np.random.default_rng(7))
    assert not np.array_equal(a[0], c[0])
    clean = render_stereo(REF, hw=(120, 160))
    assert 2.0 < np.abs(a[0].astype(float) - clean[0]).mean() < 5.0


def test_nan_markers_not_drawn():
    rig = StereoRig.default()
    hw = (240, 320)
    lost = REF.copy()
    lost[100:140] = np.nan
    left, _ = render_stereo(lost, rig, hw)
    dark = _darkness(left, rig, "left", hw)
    uv = rig.project(REF, "left", hw)
    at = dark[np.round(uv[:, 1]).astype(int), np.round(uv[:, 0]).astype(int)]
    assert (at[100:140] < 40).all()  # only the neighbours' faint tails
    assert (np.delete(at, np.s_[100:140]) > 100).all()
    # All lost: just the gel.
    empty, _ = render_stereo(np.full_like(REF, np.nan), rig, hw)
    assert np.array_equal(empty, render_mod._gel_background(rig, "left", hw))


def test_markers_outside_image_dropped_not_clipped():
    rig = StereoRig.default()
    hw = (96, 128)
    pts = np.array([[0.0, 0.0, 10.0], [200.0, 0.0, 10.0], [0.0, -300.0, 10.0], [0.0, 0.0, -50.0]])
    left, _ = render_stereo(pts, rig, hw)
    dark = _darkness(left, rig, "left", hw)
    # One dot only (the first): nothing painted along the borders.
    assert dark[0].max() < 1 and dark[-1].max() < 1 and dark[:, 0].max() < 1 and dark[:, -1].max() < 1
    n_dark = (dark > 100).sum()
    one, _ = render_stereo(pts[:1], rig, hw)
    assert np.array_equal(one, left) and n_dark > 0


def test_resolution_option_scales_geometry():
    rig = StereoRig.default()
    small = rig.project(REF, "left", (96, 128))
    big = rig.project(REF, "left", (480, 640))
    # Pixel-centre convention: u_big + 0.5 = 5 (u_small + 0.5).
    np.testing.assert_allclose(big + 0.5, 5.0 * (small + 0.5), atol=1e-9)
    for hw in [(96, 128), (480, 640), (240, 320)]:
        left, right = render_stereo(REF, rig, hw)
        assert left.shape == (*hw, 3) and right.shape == (*hw, 3)
    with pytest.raises(ValueError, match="hw"):
        render_stereo(REF, rig, (0, 10))
    with pytest.raises(ValueError, match=r"\(N, 3\)"):
        render_stereo(REF[:, :2], rig)


def test_distortion_and_rotation_follow_the_camera_model():
    rig = StereoRig(dist_coeffs=(-0.2, 0.05, 0.001, -0.001, 0.0), left_rvec=(0.02, -0.03, 0.01))
    hw = (240, 320)
    r, t = rig.sensor_to_camera("left")
    rvec, _ = cv2.Rodrigues(r)
    uv_cv, _ = cv2.projectPoints(REF.reshape(-1, 1, 3), rvec, t, rig.camera_matrix(hw), np.array(rig.dist_coeffs))
    np.testing.assert_allclose(rig.project(REF, "left", hw), uv_cv.reshape(-1, 2), atol=1e-9)
    left, _ = render_stereo(REF, rig, hw)
    dark = _darkness(left, rig, "left", hw)
    uv = uv_cv.reshape(-1, 2)
    inside = (uv[:, 0] > 2) & (uv[:, 0] < hw[1] - 3) & (uv[:, 1] > 2) & (uv[:, 1] < hw[0] - 3)
    at = dark[np.round(uv[inside, 1]).astype(int), np.round(uv[inside, 0]).astype(int)]
    assert (at > 100).all()


def test_stereo_extrinsics_convention():
    rig = StereoRig(baseline_mm=5.0)
    r, t = rig.stereo_extrinsics()
    np.testing.assert_allclose(r, np.eye(3), atol=1e-12)
    np.testing.assert_allclose(t, [-5.0, 0.0, 0.0], atol=1e-12)  # OpenCV: X_r = R X_l + T


