"""lerobot-dextac-add-markers joins the robot's marker log to a stock lerobot-record dataset frame by frame:
reset-phase rows are skipped, a hand at rest does not shift the join, a missing episode changes nothing."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dextac.datasets.markers_from_log import MarkerLogError, add_markers_from_logs
from lerobot_dextac.datasets.schema import MARKER_STEP_MM, decode_marker_cloud, read_biotip_meta
from lerobot_dextac.features import FINGERS, STATE_KEYS, marker_cloud_key, marker_valid_key
from lerobot_dextac.marker_log import MarkerLogWriter, read_session
from lerobot_dextac.tactile.biotip import N_MARKERS, dome_markers

FEATURES = {
    "observation.state": {"dtype": "float32", "shape": (len(STATE_KEYS),), "names": list(STATE_KEYS)},
    "action": {"dtype": "float32", "shape": (len(STATE_KEYS),), "names": list(STATE_KEYS)},
}
REF = {f: dome_markers() + 0.01 * k for k, f in enumerate(FINGERS)}


def _observation(rng, state=None):
    state = rng.normal(size=len(STATE_KEYS)).astype(np.float32) if state is None else state
    clouds = {f: (REF[f] + rng.normal(scale=0.1, size=(N_MARKERS, 3))).astype(np.float32) for f in FINGERS}
    for f in FINGERS:
        clouds[f][rng.choice(N_MARKERS, 20, replace=False)] = np.nan  # lost markers
    return state, clouds


def _record(tmp_path, lengths=(6, 9, 4), log=True):
    """A session as lerobot-record drives it: reset-phase observations between the recorded episodes (the
    hand at rest, so the same state as the next episode's first frame), and the dataset of the episodes."""
    from lerobot.datasets import LeRobotDataset

    rng = np.random.default_rng(7)
    writer = MarkerLogWriter(tmp_path / "logs", {"robot": "gex_dextac", "tactile": {
        "reference_mm": REF, "force_gain_n_per_mm": 0.05, "press_threshold_mm": 0.03}}) if log else None
    ds = LeRobotDataset.create("local/t", 30, FEATURES, root=tmp_path / "rec", use_videos=False)
    expected = []
    for n in lengths:
        episode = [_observation(rng) for _ in range(n)]
        for _ in range(3):  # reset phase: observed (logged), not recorded; at rest = the next first state
            state, clouds = _observation(rng, episode[0][0])
            if writer:
                writer.append(state, clouds)
        for state, clouds in episode:
            if writer:
                writer.append(state, clouds)
            ds.add_frame({"observation.state": state, "action": state, "task": "t"})
            expected.append(clouds)
        ds.save_episode()
    ds.finalize()
    if writer:
        writer.close()
    return tmp_path / "rec", expected


def test_clouds_join_the_frames_they_were_observed_with(tmp_path):
    from lerobot.datasets import LeRobotDataset

    root, expected = _record(tmp_path)
    _, rows = read_session(next((tmp_path / "logs").glob("*.markers")))
    assert len(rows) == len(expected) + 9  # the reset rows are in the log only
    report = add_markers_from_logs(root, [tmp_path / "logs"])
    assert report["added"] and report["frames"] == len(expected)
    assert [e["first_row"] for e in report["episodes"]] == [3, 12, 24]  # after each reset phase
    ds = LeRobotDataset("local/t", root=root)
    table = ds.hf_dataset.select_columns([k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))])
    table = table.with_format("numpy")
    for f in FINGERS:
        got, valid = np.asarray(table[marker_cloud_key(f)]), np.asarray(table[marker_valid_key(f)])
        want = np.stack([c[f] for c in expected])
        lost = np.isnan(want).any(-1)
        np.testing.assert_array_equal(valid, (~lost).astype(np.uint8))
        assert (
            ds.meta.features[marker_cloud_key(f)]["dtype"] == "int16" and not got[lost].any()
        )  # a lost marker: displacement 0
        cloud = decode_marker_cloud(got, valid, read_biotip_meta(root)["reference_markers_mm"][f])
        assert np.isnan(cloud[lost]).all()
        assert np.abs(cloud[~lost] - want[~lost]).max() <= MARKER_STEP_MM / 2 + 1e-5  # the 10 um rounding only
    assert all(marker_cloud_key(f) in ds.meta.stats and marker_valid_key(f) in ds.meta.stats for f in FINGERS)
    np.testing.assert_allclose(read_biotip_meta(root)["reference_markers_mm"]["index"], REF["index"], atol=1e-6)
    assert add_markers_from_logs(root, [tmp_path / "logs"])["added"] is False  # idempotent


def test_an_episode_missing_from_the_logs_leaves_the_dataset_unchanged(tmp_path):
    root, _ = _record(tmp_path, log=False)
    _record_other = MarkerLogWriter(tmp_path / "logs", {"tactile": {}})
    _record_other.append(np.zeros(len(STATE_KEYS), np.float32), {f: REF[f] for f in FINGERS})
    _record_other.close()
    before = sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*") if p.is_file())
    with pytest.raises(MarkerLogError, match=r"episode 0 \(6 frames\) is in none of the 1 marker log"):
        add_markers_from_logs(root, [tmp_path / "logs"])
    assert sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*") if p.is_file()) == before
    with pytest.raises(MarkerLogError, match="no marker log under"):
        add_markers_from_logs(root, [tmp_path / "nowhere"])


def test_cli_flags(tmp_path, capsys):
    """lerobot-dextac-add-markers --root=... --logs='[...]' --check=false; bad values exit naming them."""
    import json

    from lerobot_dextac.scripts.add_markers import main

    root, expected = _record(tmp_path)
    assert main([f"--root={root}", "--logs=[/nowhere/at/all]", "--repo_id=local/t"]) == 1
    assert "no marker log under" in capsys.readouterr().err
    assert main([f"--root={root}", f"--logs=[{tmp_path / 'logs'}]", "--repo_id=local/t", "--check=false"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert report["added"] and report["frames"] == len(expected) and "consistency" not in report
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-add-markers: --logs=\[\] names no folder"):
        main([f"--root={root}", "--logs=[]"])
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-add-markers: .*'sometimes' into a bool"):
        main([f"--root={root}", "--check=sometimes"])
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-add-markers: .*`root`"):
        main([f"--logs=[{tmp_path / 'logs'}]"])
