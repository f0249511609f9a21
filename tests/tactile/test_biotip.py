"""Eqs. (1)-(4) against hand-computed cases."""

import numpy as np
import pytest

from lerobot_dextac.tactile.biotip import (
    COP_MIN_FORCE_N,
    DOME_HALF_ANGLE_DEG,
    FORCE_GAIN_N_PER_MM,
    MIN_CONTACT_MARKERS,
    N_MARKERS,
    NO_CONTACT_COP_MM,
    PRESS_THRESHOLD_MM,
    cop_is_valid,
    dome_markers,
    read_markers,
)


def test_layout_is_415_markers_on_the_dome():
    p = dome_markers()
    assert p.shape == (N_MARKERS, 3) == (415, 3)
    np.testing.assert_allclose(np.linalg.norm(p, axis=1), 10.0, atol=1e-9)
    assert p[0].tolist() == [0.0, 0.0, 10.0]  # marker 0 is the apex
    assert (p[:, 2] >= 10.0 * np.cos(np.radians(DOME_HALF_ANGLE_DEG)) - 1e-9).all()


def test_no_contact_gives_zero_force_and_the_defined_cop():
    p = dome_markers()
    r = read_markers(p, p)
    assert r.force_n == 0.0 and r.n_pressed == 0 and not r.cop_valid
    assert r.cop_mm.tolist() == list(NO_CONTACT_COP_MM)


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
    p[[6, 8, 9], 2] -= 1.0
    r = read_markers(p, p0)
    assert r.n_valid == 414 and r.n_pressed == 3 and r.cop_valid
    np.testing.assert_allclose(r.cop_mm, p[[6, 8, 9], :2].mean(axis=0))


def test_fewer_pressed_markers_than_the_gate_read_as_no_contact():
    """The CoP spike: one (or two) markers that noise pushed past delta once moved eq. (4) onto themselves,
    up to the dome's edge at 0 N."""
    p0 = dome_markers()
    edge = np.argmax(np.hypot(p0[:, 0], p0[:, 1]))
    for n in range(1, MIN_CONTACT_MARKERS):
        p = p0.copy()
        p[[edge, edge - 1][:n], 2] -= 0.06
        r = read_markers(p, p0)
        assert r.n_pressed == 0 and r.force_n == 0.0 and not r.cop_valid
        assert r.cop_mm.tolist() == list(NO_CONTACT_COP_MM)


def test_a_contact_below_the_force_floor_has_no_cop():
    p0 = dome_markers()
    p = p0.copy()
    dz = 0.5 * COP_MIN_FORCE_N / FORCE_GAIN_N_PER_MM / MIN_CONTACT_MARKERS  # half the floor in all
    p[100:100 + MIN_CONTACT_MARKERS, 2] -= max(dz, PRESS_THRESHOLD_MM * 1.2)
    r = read_markers(p, p0, cop_min_force_n=1.0)  # a floor above this press
    assert r.n_pressed == MIN_CONTACT_MARKERS and 0 < r.force_n < 1.0
    assert not r.cop_valid and r.cop_mm.tolist() == list(NO_CONTACT_COP_MM)
    assert read_markers(p, p0, cop_min_force_n=r.force_n).cop_valid  # the floor is inclusive


def test_tracker_noise_alone_never_gives_a_cop():
    """0.01 mm per axis (the simulated tracker's figure): 2000 frames, no contact, no CoP, no force."""
    p0 = dome_markers()
    rng = np.random.default_rng(3)
    readings = [read_markers(p0 + rng.normal(0.0, 0.01, p0.shape), p0) for _ in range(2000)]
    assert not any(r.cop_valid for r in readings)
    assert max(abs(r.force_n) for r in readings) == 0.0


def test_cop_validity_rule():
    assert cop_is_valid(np.array([0.0, COP_MIN_FORCE_N, 1.0, np.nan, -2.0])).tolist() == [
        False,
        True,
        True,
        False,
        False,
    ]
