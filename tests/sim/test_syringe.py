import numpy as np
import pytest

from lerobot_dextac.sim.scene import build_model
from lerobot_dextac.sim.syringe import SIZES_ML, sample_pose, syringe_spec


def test_sizes_and_unknown_size_error():
    assert SIZES_ML == (20, 30, 50, 60)
    with pytest.raises(ValueError, match=r"unknown syringe size 40.*\[20, 30, 50, 60\]"):
        syringe_spec(40)


def test_pose_is_seeded_and_within_range():
    spec = syringe_spec(30)
    a, b, c = sample_pose(spec, 3), sample_pose(spec, 3), sample_pose(spec, 4)
    np.testing.assert_array_equal(a.origin_m, b.origin_m)
    assert not np.allclose(a.origin_m, c.origin_m)
    nominal = sample_pose.__globals__["NOMINAL_REST_FACE"] + spec.rest_gap_m * a.axis
    assert np.linalg.norm(a.origin_m - nominal) < 0.006


@pytest.mark.parametrize("seed", [-1, 2**31, 1.5, "3", True])
def test_bad_seed(seed):
    with pytest.raises(ValueError, match="seed must be an integer"):
        sample_pose(syringe_spec(30), seed)


def test_bad_offset_and_asset_path(tmp_path):
    spec = syringe_spec(30)
    with pytest.raises(ValueError, match="extra syringe offset"):
        sample_pose(spec, 0, np.array([0.05, 0, 0]))
    with pytest.raises(FileNotFoundError, match="scene MJCF not found"):
        build_model(spec, sample_pose(spec, 0), tmp_path / "missing.xml")
