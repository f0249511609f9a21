"""lerobot-dextac-demos and -filter take lerobot-record's --dataset.* (LeRobot's DatasetRecordConfig)."""

from __future__ import annotations

from pathlib import Path

import pytest

from lerobot_dextac.recording.demos import parse_config


def test_dataset_flags_are_lerobot_records(tmp_path):
    cfg = parse_config(["--sizes=[30,50]", f"--dataset.root={tmp_path}/demos/dextac_{{size}}ml",
                        "--dataset.repo_id=me/dextac_{size}ml", "--dataset.num_episodes=4",
                        "--dataset.episode_time_s=2", "--dataset.rgb_encoder.crf=35", "--dataset.private=true",
                        "--dataset.tags=[sim]"])
    assert cfg.target(50) == ("me/dextac_50ml", tmp_path / "demos" / "dextac_50ml",
                              "Grasp the 50 mL syringe and push its plunger to the stop")
    assert cfg.dataset.num_episodes == 4 and cfg.max_frames_per_demo() == 60  # 2 s at 30 Hz
    assert cfg.dataset.video is True and cfg.dataset.rgb_encoder.g == 10 and cfg.dataset.rgb_encoder.crf == 35
    assert cfg.dataset.push_to_hub is False and cfg.dataset.private is True and cfg.dataset.tags == ["sim"]
    from lerobot.utils.constants import HF_LEROBOT_HOME

    assert parse_config([]).target(30)[1] == Path(HF_LEROBOT_HOME) / "local" / "dextac_30ml"  # as lerobot-record


@pytest.mark.parametrize(("args", "message"), [
    (["--sizes=[30,50]", "--dataset.root=data/one"], r"--dataset.root must contain \{size\}"),
    (["--sizes=[25]"], r"unknown syringe size\(s\) \[25\] mL; allowed: \[20, 30, 50, 60\]"),
    (["--dataset.fps=15"], r"--dataset.fps must be 30"),
    (["--dataset.num_episodes=0"], r"num_episodes must be >= 1"),
    (["--start=closed"], r"start must be 'open' or 'grasped'"),
])
def test_bad_values_are_named(args, message):
    with pytest.raises(ValueError, match=message):
        parse_config(args)


def test_push_to_hub_uses_lerobots_upload_with_our_card(tmp_path, monkeypatch):
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.scripts import demos

    pushed = []
    monkeypatch.setattr(LeRobotDataset, "push_to_hub", lambda self, **kw: pushed.append((self.repo_id, kw)))
    root = tmp_path / "d"
    assert demos.main(["--dataset.num_episodes=1", "--max_frames=3", "--image_hw=[16,16]", "--dataset.video=false",
                       f"--dataset.root={root}", "--dataset.repo_id=me/dextac_{size}ml", "--dataset.push_to_hub=true",
                       "--dataset.private=true", "--dataset.tags=[sim]"]) == 0
    (repo_id, kw), = pushed
    assert repo_id == "me/dextac_30ml" and kw["private"] is True and {"dextac", "sim"} <= set(kw["tags"])
    assert "observation.tactile.thumb_markers_disp_10um" in kw["dataset_description"]  # our feature table
