"""Marker clouds in datasets: int16 displacements in 10 um steps, and the integrity bound on what that
rounding can change in eqs. (2)-(4)."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dextac.datasets import integrity
from lerobot_dextac.datasets.schema import MARKER_STEP_MM, decode_marker_cloud, encode_marker_cloud
from lerobot_dextac.features import FINGERS, STATE_KEYS
from lerobot_dextac.tactile import biotip

REF = biotip.dome_markers()


def _pressed_clouds(n_frames: int, seed: int = 0) -> np.ndarray:
    """A dent growing under the apex, with the tracker's 0.01 mm noise and a few lost markers: many markers
    sit near eq. (2)'s threshold, where rounding can flip them."""
    rng = np.random.default_rng(seed)
    clouds = np.empty((n_frames, len(REF), 3))
    r = np.linalg.norm(REF[:, :2], axis=1)
    for t in range(n_frames):
        depth = 0.8 * (t + 1) / n_frames
        dz = -depth * np.exp(-(r / 3.0) ** 2)
        clouds[t] = REF + np.stack([0.1 * dz * REF[:, 0] / 10, 0.1 * dz * REF[:, 1] / 10, dz], 1)
        clouds[t] += rng.normal(0, 0.01, REF.shape)
        clouds[t, rng.choice(len(REF), 5, replace=False)] = np.nan
    return clouds


def _state_of(clouds_by_finger: dict[str, np.ndarray]) -> np.ndarray:
    names = list(STATE_KEYS)
    t = len(next(iter(clouds_by_finger.values())))
    state = np.zeros((t, len(names)), np.float32)
    for f, clouds in clouds_by_finger.items():
        for r in range(t):
            reading = biotip.read_markers(clouds[r], REF)
            state[r, names.index(f"{f}.force_n")] = reading.force_n
            state[r, names.index(f"{f}.cop_x_mm")], state[r, names.index(f"{f}.cop_y_mm")] = reading.cop_mm
    return state


def test_round_trip_within_half_a_step_and_lost_markers_back_to_nan():
    cloud = _pressed_clouds(3)
    steps, valid = encode_marker_cloud(cloud, REF)
    assert steps.dtype == np.int16 and valid.dtype == np.uint8
    lost = np.isnan(cloud).any(-1)
    np.testing.assert_array_equal(valid, (~lost).astype(np.uint8))
    assert not steps[lost].any()
    back = decode_marker_cloud(steps, valid, REF)
    assert np.isnan(back[lost]).all()
    assert np.abs(back[~lost] - cloud[~lost]).max() <= MARKER_STEP_MM / 2 + 1e-9


def test_a_cloud_far_from_its_reference_is_refused():
    with pytest.raises(ValueError, match="moved 400.0 mm"):
        encode_marker_cloud(REF + np.array([0.0, 0.0, 400.0]), REF)


def test_bound_holds_the_true_reading_and_catches_a_corruption():
    true = {f: _pressed_clouds(60, seed=i) for i, f in enumerate(FINGERS)}
    state = _state_of(true)  # what the robot reported, from the unrounded clouds
    stored = {f: decode_marker_cloud(*encode_marker_cloud(c, REF), REF) for f, c in true.items()}
    names = list(STATE_KEYS)
    errs = integrity.force_cop_errors(state, names, stored)
    assert errs["force_n"].max() <= integrity.FORCE_TOL_N and errs["cop_mm"].max() <= integrity.COP_TOL_MM
    assert errs["force_dev_n"].max() > 1e-4  # the rounding did change eq. (3): the bound is needed
    bad = state.copy()
    bad[30, names.index("index.force_n")] += 0.05
    bad[40, names.index("thumb.cop_x_mm")] += 1.0
    errs = integrity.force_cop_errors(bad, names, stored)
    # The bound is worst-case: markers on the threshold may all flip one way, which can hide a few
    # tenths of a mm of CoP at the dent's rim (0.27 mm here), never a mm.
    assert errs["force_n"][30, 1] > 0.02 and errs["cop_mm"][40, 0] > 0.5
