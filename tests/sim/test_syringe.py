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


def test_pose_range_scales_each_seeds_draw():
    """The same seed draws the same four numbers: a range twice as wide puts the syringe twice as far off."""
    from lerobot_dextac.sim.syringe import NOMINAL_REST_FACE, SyringePoseRange, nominal_axis

    spec = syringe_spec(30)
    nominal = NOMINAL_REST_FACE + spec.rest_gap_m * nominal_axis()
    base = sample_pose(spec, 7)
    double = sample_pose(spec, 7, pose_range=SyringePoseRange(8.0, 6.0, 6.0, 16.0))
    np.testing.assert_allclose(double.origin_m - nominal, 2 * (base.origin_m - nominal), atol=1e-12)
    zero = sample_pose(spec, 7, pose_range=SyringePoseRange(0.0, 0.0, 0.0, 0.0))
    np.testing.assert_allclose(zero.origin_m, nominal, atol=1e-12)
    np.testing.assert_allclose(zero.rotation, sample_pose(spec, 8, pose_range=SyringePoseRange(0, 0, 0, 0)).rotation)
    lateral_only = sample_pose(spec, 7, pose_range=SyringePoseRange(4.0, 0.0, 0.0, 0.0))
    assert abs(lateral_only.origin_m[0] - nominal[0]) <= 0.004 + 1e-12  # lateral = the hand's x axis
    np.testing.assert_allclose(lateral_only.origin_m[1:], nominal[1:], atol=1e-12)


@pytest.mark.parametrize("field,value", [("lateral_mm", -1.0), ("normal_mm", 13.0), ("axial_mm", float("nan")),
                                         ("roll_deg", 45.0)])
def test_bad_pose_range_names_the_field(field, value):
    from lerobot_dextac.sim.syringe import SyringePoseRange

    with pytest.raises(ValueError, match=rf"pose_range\.{field} must be in"):
        sample_pose(syringe_spec(30), 0, pose_range=SyringePoseRange(**{field: value}))


def test_pose_offset_moves_every_seeds_draw_by_the_same_amount():
    """A robustness point's offset shifts and rolls the seed's own draw: the same syringe, moved."""
    from lerobot_dextac.sim.syringe import SyringePoseOffset, nominal_axis

    spec = syringe_spec(30)
    for seed in (1000, 1001):
        base = sample_pose(spec, seed)
        moved = sample_pose(spec, seed, pose_offset=SyringePoseOffset(lateral_mm=6.0, normal_mm=-3.0))
        axis = nominal_axis()
        normal = np.cross(axis, [1.0, 0.0, 0.0])  # the range's normal direction (z x lateral)
        np.testing.assert_allclose(moved.origin_m - base.origin_m, [0.006, 0, 0] - 0.003 * normal, atol=1e-12)
        rolled = sample_pose(spec, seed, pose_offset=SyringePoseOffset(roll_deg=10.0))
        np.testing.assert_allclose(rolled.origin_m, base.origin_m, atol=1e-12)
        cos = float(rolled.rotation[:, 0] @ base.rotation[:, 0])
        assert cos == pytest.approx(np.cos(np.radians(10.0)), abs=1e-9)


@pytest.mark.parametrize("kw,match", [
    ({"lateral_mm": 10.0, "normal_mm": 8.0}, r"is 12\.8 mm long; at most 12 mm"),
    ({"roll_deg": -31.0}, r"pose_offset\.roll_deg must be in \[-30, 30\] degrees, got -31"),
    ({"axial_mm": float("inf")}, "pose_offset fields must be finite numbers"),
])
def test_bad_pose_offset_names_the_value(kw, match):
    from lerobot_dextac.sim.syringe import SyringePoseOffset

    with pytest.raises(ValueError, match=match):
        sample_pose(syringe_spec(30), 0, pose_offset=SyringePoseOffset(**kw))
