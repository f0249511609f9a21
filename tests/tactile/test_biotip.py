"""Eqs. (1)-(4) against hand-computed cases."""

import numpy as np
import pytest

from lerobot_dextac.tactile.biotip import (
    DOME_HALF_ANGLE_DEG,
    FORCE_GAIN_N_PER_MM,
    N_MARKERS,
    PRESS_THRESHOLD_MM,
    dome_markers,
    read_markers,
)


def test_layout_is_415_markers_on_the_dome():
    p = dome_markers()
    assert p.shape == (N_MARKERS, 3) == (415, 3)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 10.0, atol=1e-9)
    assert p[0].tolist() == [0.0, 0.0, 10.0]  # marker 0 is the apex
    assert (p[:, 2] >= 10.0 * np.cos(np.radians(DOME_HALF_ANGLE_DEG)) - 1e-9).all()


def test_no_contact_gives_zero_force_and_mean_cop():
    p = dome_markers()
    r = read_markers(p, p)
    assert r.force_n == 0.0 and r.n_pressed == 0
    np.testing.assert_allclose(r.cop_mm, p[:, :2].mean(axis=0))


def test_known_indentation_gives_known_pressed_set_force_and_cop():
    p0 = dome_markers()
    p = p0.copy()
    idx = [3, 10, 42]
    p[idx, 2] -= 0.5  # three markers pushed 0.5 mm inward
    p[7, 2] -= PRESS_THRESHOLD_MM * 0.5  # below the threshold: not pressed
    r = read_markers(p, p0)
    assert r.n_pressed == 3
    assert r.displacement_sum_mm == pytest.approx(-1.5)
    assert r.force_n == pytest.approx(1.5 * FORCE_GAIN_N_PER_MM)
    np.testing.assert_allclose(r.cop_mm, p[idx, :2].mean(axis=0))


def test_lost_markers_are_masked_not_pressed():
    p0 = dome_markers()
    p = p0.copy()
    p[5] = np.nan
    p[6, 2] -= 1.0
    r = read_markers(p, p0)
    assert r.n_valid == 414 and r.n_pressed == 1
    np.testing.assert_allclose(r.cop_mm, p[6, :2])
