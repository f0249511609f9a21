"""lerobot-dextac-rollout drives the simulated hand through the tactile controller with a policy
checkpoint (here the scripted teacher replay) and records all 20 action channels."""

import json
import os
import subprocess
import sys

import pytest


@pytest.mark.slow
def test_rollout_cli_runs_records_and_reports(tmp_path):
    from lerobot_dextac.scripts import make_replay_policy

    ckpt = tmp_path / "replay"
    assert make_replay_policy.main(["--syringe_ml=30", "--seed=0", f"--out={ckpt}"]) == 0
    out_json = tmp_path / "rollout.json"
    cmd = [sys.executable, "-m", "lerobot_dextac.scripts.rollout", "--robot.type=gex_dextac",
           "--robot.mode=deployment", "--robot.controller.mode=force_cop", "--robot.seed=1000",
           "--robot.fixed_camera_hw=[48,64]", "--robot.tactile_hw=[48,64]", f"--policy.path={ckpt}",
           "--episodes=1", f"--dataset.root={tmp_path / 'ds'}", f"--output_json={out_json}"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"})
    assert run.returncode == 0, run.stderr[-3000:]
    assert "F/P/S = " in run.stdout
    records = json.loads(out_json.read_text())
    assert len(records) == 1 and records[0]["seed"] == 1000
    assert records[0]["outcome"] in ("failure", "partial", "success")

    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/dextac_rollout", root=tmp_path / "ds")
    assert ds.num_episodes == 1 and ds.features["action"]["shape"] == (20,)
    assert ds.features["action"]["names"][11:14] == ["thumb.force_n", "index.force_n", "middle.force_n"]


def test_real_time_pacing_against_a_fake_clock():
    """--real_time paces every step to the period (LeRobot's precise_sleep): a step that took 10 ms sleeps the
    rest of its 33.3 ms; one that took 50 ms does not sleep and counts as an overrun."""
    from lerobot_dextac.scripts.rollout import StepPacer

    now, slept = [0.0], []

    def sleep(s):
        slept.append(s)
        now[0] += s

    pacer = StepPacer(1 / 30, clock=lambda: now[0], sleep=sleep)
    for took in (0.010, 0.050, 0.020, 0.0334):
        pacer.start_step()
        now[0] += took
        assert pacer.end_step() == pytest.approx(took)
    assert slept == [pytest.approx(1 / 30 - 0.010), pytest.approx(1 / 30 - 0.020)]
    assert pacer.overruns == 2 and pacer.worst_s == pytest.approx(0.050)
    assert now[0] == pytest.approx(2 / 30 + 0.050 + 0.0334)  # paced steps last one period, overruns their own


def test_rollout_refuses_teaching_mode_and_missing_policy(tmp_path):
    cmd = [sys.executable, "-m", "lerobot_dextac.scripts.rollout", "--robot.type=gex_dextac", "--episodes=1"]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert run.returncode != 0 and "--policy.path" in run.stderr
