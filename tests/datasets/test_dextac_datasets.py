"""Dataset schema, demos writer, integrity checks, sample filter, dataset card, bad dataset roots."""

from __future__ import annotations

import json
import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

import lerobot_dextac  # noqa: F401
from lerobot_dextac.datasets import integrity, sample_filter, schema
from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    COP_VALID_KEY,
    FINGERS,
    STATE_KEYS,
    marker_cloud_key,
    marker_valid_key,
)
from lerobot_dextac.robots.gex_dextac import sim_backend

HW = (48, 64)  # tactile dots are sub-pixel below about 40x50: contact would not show
FRAMES = 24


@pytest.fixture(scope="module")
def demo_root(tmp_path_factory):
    """Two short demonstrations starting grasped (contact from the first frame)."""
    from lerobot_dextac.recording.demos import record_size

    root = tmp_path_factory.mktemp("demos") / "dextac_30ml"
    summary = record_size(30, 2, root, "local/dextac_30ml", start="grasped", image_hw=HW, seed=3, max_frames=FRAMES)
    assert summary["frames"] == 2 * FRAMES
    return root


def test_schema_matches_what_lerobot_record_builds():
    from lerobot.datasets import aggregate_pipeline_dataset_features, create_initial_features
    from lerobot.processor import make_default_processors
    from lerobot.utils.feature_utils import combine_feature_dicts

    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

    robot = GexDextac(GexDextacConfig(fixed_camera_hw=HW, tactile_hw=HW))
    t, _, o = make_default_processors()
    recorded = combine_feature_dicts(  # the same calls as lerobot_record.record()
        aggregate_pipeline_dataset_features(pipeline=t, initial_features=create_initial_features(
            action=robot.action_features), use_videos=True),
        aggregate_pipeline_dataset_features(pipeline=o, initial_features=create_initial_features(
            observation=robot.observation_features), use_videos=True),
    )
    ours = schema.dataset_features(HW, HW, use_videos=True, markers=False)
    assert schema.schema_differences(recorded, ours) == []
    with_markers = schema.dataset_features(HW, HW, use_videos=True, markers=True)
    assert set(with_markers) - set(ours) == {k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))} | {
        COP_VALID_KEY}
    assert with_markers[marker_cloud_key("thumb")]["shape"] == (415, 3)
    assert ours["observation.state"]["names"] == list(STATE_KEYS) and ours["action"]["names"] == list(ACTION_KEYS)
    assert {f"observation.images.{c}" for c in CAMERAS} <= set(ours)


def test_demos_load_and_pass_integrity(demo_root):
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/dextac_30ml", root=demo_root)
    assert ds.meta.total_episodes == 2 and len(ds) == 2 * FRAMES and ds.fps == 30
    item = ds[FRAMES + 3]
    assert item["observation.images.thumb_tactile_left"].shape == (3, *HW)
    assert item[marker_cloud_key("index")].shape == (415, 3)
    rep = integrity.check_dataset(demo_root, "local/dextac_30ml")
    assert rep.ok, rep.failures
    assert rep.contact_frames_checked > 0 and rep.max_force_err_n < integrity.FORCE_TOL_N
    # The simulated tracker lost markers in contact (the default dropout), yet nothing stored is NaN:
    # lost markers sit at P_i(0) with mask 0, and LeRobot's stock stats stay finite.
    masks = np.asarray(ds.hf_dataset.select_columns([marker_valid_key(f) for f in FINGERS]).with_format("numpy")[
        marker_valid_key("thumb")])
    assert masks.shape == (2 * FRAMES, 415) and 0 < (masks == 0).sum() < 0.2 * masks.size
    for f in FINGERS:
        for key in (marker_cloud_key(f), marker_valid_key(f)):
            for stat, value in ds.meta.stats[key].items():
                assert np.all(np.isfinite(np.asarray(value, dtype=np.float64))), (key, stat)
    log = schema.read_episode_log(demo_root)
    assert [e["seed"] for e in log] == [3, 4] and all(e["frames"] == FRAMES for e in log)
    assert sim_backend.registered_worlds() == {} or all(
        not k.startswith("demos-") for k in sim_backend.registered_worlds()
    )


def test_integrity_cli_flags(demo_root, capsys):
    """python -m lerobot_dextac.datasets.integrity --root=DIR --repo_id=ID; bad values exit naming them."""
    assert integrity.main([f"--root={demo_root}", "--repo_id=local/dextac_30ml"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["failures"] == [] and out["episodes"] == 2
    prog = r"python -m lerobot_dextac\.datasets\.integrity"
    with pytest.raises(SystemExit, match=rf"^{prog}: .*`root`"):
        integrity.main(["--repo_id=local/dextac_30ml"])
    with pytest.raises(SystemExit, match=rf"^{prog}: --repo_id must not be empty, got ''"):
        integrity.main([f"--root={demo_root}", "--repo_id="])
    with pytest.raises(SystemExit):
        integrity.main([f"--root={demo_root}", "--repo-id=local/dextac_30ml"])  # the argparse spelling is gone


def test_integrity_detects_bad_data(demo_root):
    from lerobot.datasets import LeRobotDataset

    ds = LeRobotDataset("local/dextac_30ml", root=demo_root)
    keys = [k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))]
    tab = ds.hf_dataset.select_columns(["observation.state"] + keys).with_format("numpy")
    state = np.asarray(tab["observation.state"][:FRAMES]).copy()
    tactile = schema.read_biotip_meta(demo_root)
    clouds = integrity.stored_clouds({k: np.asarray(tab[k][:FRAMES]) for k in keys}, tactile)
    names = list(STATE_KEYS)
    errs = integrity.force_cop_errors(state, names, clouds, tactile)
    assert errs["force_n"].max() < integrity.FORCE_TOL_N and errs["cop_mm"].max() < integrity.COP_TOL_MM
    assert 0 < errs["force_dev_n"].max() < 0.05  # the 10 um steps change eq. (3) a little, never a lot
    state[5, names.index("thumb.force_n")] += 0.2
    state[7, names.index("middle.cop_y_mm")] -= 1.0
    errs = integrity.force_cop_errors(state, names, clouds, tactile)
    # What the rounding can explain is taken off (worst case: up to a few tenths of a mm of CoP where
    # markers sit on the press threshold); most of a 0.2 N / 1 mm corruption must still show.
    assert errs["force_n"][5, 0] > 0.15 and errs["cop_mm"][7, 2] > 0.5
    rep = integrity.check_dataset(demo_root, "local/dextac_30ml", expected_frames={0: FRAMES + 1, 1: FRAMES})
    assert any("recording log says" in f for f in rep.failures)


def test_cop_labels_are_gated_and_flagged(demo_root):
    """Every stored CoP with no contact (F below the CoP floor) is the defined value, in the state and in the
    action, and the flags say which frames hold a contact location."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.tactile.biotip import NO_CONTACT_COP_MM, cop_is_valid

    ds = LeRobotDataset("local/dextac_30ml", root=demo_root)
    tab = ds.hf_dataset.select_columns(["observation.state", "action", COP_VALID_KEY]).with_format("numpy")
    flags = np.asarray(tab[COP_VALID_KEY])
    for column in ("observation.state", "action"):
        v = np.asarray(tab[column], np.float64)
        for j, f in enumerate(FINGERS):
            force = v[:, STATE_KEYS.index(f"{f}.force_n")]
            cop = v[:, [STATE_KEYS.index(f"{f}.cop_x_mm"), STATE_KEYS.index(f"{f}.cop_y_mm")]]
            off = ~cop_is_valid(force)
            assert (cop[off] == np.asarray(NO_CONTACT_COP_MM)).all(), (column, f)
            if column == "observation.state":
                assert flags[:, j].tolist() == (~off).astype(np.uint8).tolist()
    assert 0 < flags.sum() < flags.size  # contact and no contact both recorded


def test_integrity_fails_a_cop_without_contact_or_off_the_gel():
    from lerobot_dextac.tactile.biotip import COP_MIN_FORCE_N

    names = list(STATE_KEYS)
    rows = np.zeros((4, 20))
    rows[:, names.index("index.force_n")] = [0.0, 1.0, 1.0, COP_MIN_FORCE_N / 2]
    rows[1, names.index("index.cop_x_mm")] = 4.0  # in contact: fine
    assert integrity.cop_label_problem(rows, names) is None
    spike = rows.copy()
    spike[3, names.index("index.cop_x_mm")] = 5.24  # the doctor's spike: a CoP at (almost) no force
    problem = integrity.cop_label_problem(spike, names)
    assert "without contact" in problem and "frame 3" in problem
    off = rows.copy()
    off[2, names.index("index.cop_y_mm")] = 12.0
    assert "off the gel" in integrity.cop_label_problem(off, names)


def test_integrity_refuses_a_dataset_recorded_before_the_gate(demo_root, tmp_path):
    import shutil

    old = tmp_path / "old"
    shutil.copytree(demo_root, old)
    meta = json.loads((old / schema.BIOTIP_META).read_text())
    del meta["min_contact_markers"], meta["cop_min_force_n"]
    (old / schema.BIOTIP_META).write_text(json.dumps(meta))
    rep = integrity.check_dataset(old, "local/dextac_30ml", image_frames_per_episode=0)
    assert any("no contact gate" in f for f in rep.failures), rep.failures


def test_card_lists_features_with_units(demo_root):
    text = (demo_root / "README.md").read_text()
    assert "task_categories:" in text and "LeRobot" in text
    for needle in (
        "`observation.state`",
        "`thumb.force_n` | N",
        "`joint1.pos` | rad",
        "`index.cop_x_mm` | mm",
        "`observation.tactile.middle_markers_disp_10um`",
        "observation.images.index_tactile_right",
        "Sensor frame".lower(),
    ):
        assert needle.lower() in text.lower(), needle


def test_sample_filter_keeps_frames_with_half_degree_change(demo_root, tmp_path):
    from lerobot.datasets import LeRobotDataset

    src = LeRobotDataset("local/dextac_30ml", root=demo_root)
    tab = src.hf_dataset.select_columns(["observation.state", "action", "episode_index"]).with_format("numpy")
    st, ac = np.asarray(tab["observation.state"]), np.asarray(tab["action"])
    expected = np.degrees(np.abs(ac[:, :11] - st[:, :11]).max(axis=1)) >= 0.5
    assert 0 < expected.sum() < len(expected), "the fixture should have both kinds of frames"
    assert np.array_equal(sample_filter.keep_mask(src), expected)
    summary = sample_filter.filter_dataset(demo_root, tmp_path / "filtered", 0.5, "local/dextac_30ml")
    assert summary["kept_frames"] == int(expected.sum())
    out = LeRobotDataset("local/f", root=tmp_path / "filtered")
    assert len(out) == int(expected.sum())
    rep = integrity.check_dataset(tmp_path / "filtered", "local/f")
    # The only expected finding: the recording log counts the frames before the filter.
    assert [f for f in rep.failures if "recording log says" not in f] == [], rep.failures
    assert "0.5 deg" in (tmp_path / "filtered" / "README.md").read_text()
    with pytest.raises(FileExistsError):
        sample_filter.filter_dataset(demo_root, tmp_path / "filtered")
    # A subset of the episodes (the data-efficiency suite's first N per size): the others are left out whole.
    ep = np.asarray(tab["episode_index"])
    one = sample_filter.filter_dataset(demo_root, tmp_path / "first", 0.5, "local/dextac_30ml", episodes=[1])
    assert one["kept_frames"] == int((expected & (ep == 1)).sum()) and one["src_frames"] == int((ep == 1).sum())
    assert LeRobotDataset("local/g", root=tmp_path / "first").meta.total_episodes == 1
    with pytest.raises(ValueError, match=r"episodes \[7\] are not in"):
        sample_filter.filter_dataset(demo_root, tmp_path / "bad", 0.5, "local/dextac_30ml", episodes=[0, 7])
    assert not (tmp_path / "bad").exists()  # refused before anything was written


def test_root_with_other_schema_is_refused_and_left_intact(demo_root):
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.recording.demos import record_size

    before = json.loads((demo_root / "meta" / "info.json").read_text())
    with pytest.raises(schema.SchemaMismatch, match="different schema"):
        record_size(30, 1, demo_root, "local/dextac_30ml", image_hw=(16, 16), max_frames=3, resume=True)
    with pytest.raises(FileExistsError, match="--resume"):
        record_size(30, 1, demo_root, "local/dextac_30ml", image_hw=HW, max_frames=3)
    assert json.loads((demo_root / "meta" / "info.json").read_text()) == before
    assert LeRobotDataset("local/dextac_30ml", root=demo_root).meta.total_episodes == 2


def test_check_root_on_foreign_folder(tmp_path):
    (tmp_path / "x.txt").write_text("not a dataset")
    with pytest.raises(FileExistsError, match="not a LeRobot dataset"):
        schema.check_root(tmp_path, schema.dataset_features(HW, HW))
    assert (tmp_path / "x.txt").read_text() == "not a dataset"


def test_sensor_failure_mid_episode_keeps_saved_episodes(tmp_path, monkeypatch):
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.recording.demos import record_size

    real_step = sim_backend.SimHandBackend.teach_step

    def failing_step(self, hold_frames=None):
        real_step(self, hold_frames)
        if self.demo_index == 1 and self.sim.n_steps == 4:
            self.inject_sensor_fault("thumb", "camera unplugged")

    monkeypatch.setattr(sim_backend.SimHandBackend, "teach_step", failing_step)
    root = tmp_path / "ds"
    # The camera stays dead: its last good frame is repeated 15 times (max_held_sensor_frames), then the fault.
    with pytest.raises(sim_backend.SensorFault, match=r"thumb fingertip failed: .*16 frames in a row"):
        record_size(30, 3, root, "local/f", image_hw=HW, max_frames=24)
    ds = LeRobotDataset("local/f", root=root)
    assert ds.meta.total_episodes == 1 and len(ds) == 24
    assert ds[23]["observation.state"].shape == (20,)
    assert not [k for k in sim_backend.registered_worlds() if k.startswith("demos-")], "world left registered"


def test_tactile_parameters_are_stored_with_the_dataset(demo_root):
    from lerobot_dextac.tactile import biotip

    meta = schema.read_biotip_meta(demo_root)
    assert meta["force_gain_n_per_mm"] == biotip.FORCE_GAIN_N_PER_MM
    assert set(meta["reference_markers_mm"]) == set(FINGERS)
    assert meta["reference_markers_mm"]["thumb"].shape == (415, 3)
