"""The simulated gel: pressing a flat surface onto the pad gives a force reading (eq. 3 x gain) that
matches the applied force, and a tilted contact moves the CoP towards the contact."""

import numpy as np
import pytest

from lerobot_dextac.tactile.biotip import read_markers
from lerobot_dextac.tactile.gel_model import GelModel, PadContact


def _press(gel, force_n, tilt_deg=0.0):
    th = np.radians(tilt_deg)
    n = np.array([np.sin(th), 0.0, np.cos(th)])
    c = PadContact(point_m=n * 0.01, normal_into_object=n, penetration_m=0.001, force_on_pad_n=-force_n * n)
    return gel.markers([c], np.zeros(3), np.eye(3))


@pytest.mark.parametrize("force", [1.0, 2.0, 3.0, 5.0])
def test_force_reading_is_calibrated(force):
    gel = GelModel()
    r = read_markers(_press(gel, force), gel.reference_mm)
    assert r.force_n == pytest.approx(force, rel=0.05)
    assert np.linalg.norm(r.cop_mm) < 0.2  # pressed at the apex


def test_tilted_contact_moves_cop_and_markers_move_inwards():
    gel = GelModel()
    markers = _press(gel, 2.0, tilt_deg=20.0)
    r = read_markers(markers, gel.reference_mm)
    assert r.cop_mm[0] == pytest.approx(10 * np.sin(np.radians(20)), abs=0.6)
    moved = np.linalg.norm(markers - gel.reference_mm, axis=1) > 0.05
    radial = ((markers - gel.reference_mm) * gel.reference_mm).sum(1)
    assert (radial[moved] < 0).mean() > 0.9


def test_shear_follows_tangential_force():
    gel = GelModel()
    n = np.array([0.0, 0.0, 1.0])
    c = PadContact(point_m=n * 0.01, normal_into_object=n, penetration_m=0.001,
                   force_on_pad_n=np.array([0.8, 0.0, -2.0]))
    shift = gel.markers([c], np.zeros(3), np.eye(3)) - gel.reference_mm
    assert shift[0, 0] == pytest.approx(0.4, rel=0.05)  # 0.8 N / 2 N per mm at the contact centre
