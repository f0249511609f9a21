"""The dextac_replay scripted policy: checkpoint round trip through LeRobot's loaders, replay order,
bad features; and (slow) the real lerobot-eval CLI with it, then lerobot-dextac-report."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from env_test_sizes import HW
from lerobot.configs import FeatureType, PolicyFeature, PreTrainedConfig
from lerobot.utils.constants import ACTION, OBS_STATE


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    from lerobot_dextac.scripts.make_replay_policy import main

    out = tmp_path_factory.mktemp("replay") / "ckpt"
    assert main(["--syringe_ml=30", "--seed=0", f"--out={out}"]) == 0
    return out


def test_checkpoint_files_and_provenance(checkpoint):
    assert {p.name for p in checkpoint.iterdir()} >= {
        "config.json", "model.safetensors", "policy_preprocessor.json", "policy_postprocessor.json"}
    cfg = json.loads((checkpoint / "config.json").read_text())
    assert cfg["type"] == "dextac_replay"
    assert (cfg["demo_syringe_ml"], cfg["demo_seed"], cfg["demo_outcome"]) == (30, 0, "success")


def test_loads_through_lerobot_and_replays_the_demo(checkpoint, demo):
    from lerobot.policies.factory import get_policy_class, make_policy, make_pre_post_processors

    from lerobot_dextac.envs.configs import DextacSyringeEnvConfig

    cfg = PreTrainedConfig.from_pretrained(checkpoint)
    cfg.pretrained_path = checkpoint
    assert get_policy_class(cfg.type).name == "dextac_replay"
    policy = make_policy(cfg=cfg, env_cfg=DextacSyringeEnvConfig())  # what lerobot-eval does
    pre, post = make_pre_post_processors(cfg, pretrained_path=str(checkpoint), preprocessor_overrides={
        "device_processor": {"device": "cpu"}, "rename_observations_processor": {"rename_map": {}}})
    np.testing.assert_allclose(policy.taught_actions.numpy(), demo.actions, atol=1e-6)  # same teacher, same seed
    batch = {OBS_STATE: torch.zeros(2, 20), "observation.images.fixed_rgb": torch.zeros(2, 3, *HW)}
    policy.reset()
    T = len(demo.actions)
    out = [post(policy.select_action(pre(dict(batch)))) for _ in range(T + 3)]
    assert all(a.shape == (2, 20) for a in out)
    np.testing.assert_allclose(torch.stack(out)[:, 0].numpy(), np.concatenate([demo.actions, demo.actions[[-1] * 3]]),
                               atol=1e-6)  # the sequence, then the last action held
    policy.reset()
    np.testing.assert_allclose(policy.select_action(batch)[1].numpy(), demo.actions[0], atol=1e-6)


def test_feature_mismatches_are_clear_errors(checkpoint):
    from lerobot_dextac.policies.dextac_replay.configuration_dextac_replay import DextacReplayConfig
    from lerobot_dextac.policies.dextac_replay.modeling_dextac_replay import DextacReplayPolicy

    bad = DextacReplayConfig(n_actions=3, device="cpu",
                             output_features={ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(11,))})
    with pytest.raises(ValueError, match=r"shape \(20,\) in ACTION_KEYS order"):
        DextacReplayPolicy(bad)
    policy = DextacReplayPolicy(DextacReplayConfig(n_actions=3, device="cpu"))
    with pytest.raises(ValueError, match="must have 20 values in STATE_KEYS order"):
        policy.select_action({OBS_STATE: torch.zeros(1, 14)})
    with pytest.raises(ValueError, match="expects 'observation.state'"):
        policy.select_action({"observation.images.fixed_rgb": torch.zeros(1, 3, 8, 8)})
    with pytest.raises(ValueError, match=r"taught actions must be \(3, 20\)"):
        policy.set_actions(np.zeros((4, 20)))


@pytest.mark.slow
def test_lerobot_eval_cli_with_replay_policy_then_report(checkpoint, tmp_path):
    """The real lerobot-eval, vectorised (batch 2, async forkserver workers), headless, with videos; then
    the report reads its outcome records."""
    out = tmp_path / "eval"
    env = {**os.environ, "MUJOCO_GL": "egl"}
    cmd = [str(Path(sys.executable).with_name("lerobot-eval")), f"--policy.path={checkpoint}",
           "--env.type=dextac_syringe", "--env.syringe_ml=30", "--env.controller.mode=force_cop",
           "--eval.n_episodes=2", "--eval.batch_size=2", "--policy.device=cpu", f"--output_dir={out}",
           f"--env.observation_height={HW[0]}", f"--env.observation_width={HW[1]}",
           f"--env.tactile_height={HW[0]}", f"--env.tactile_width={HW[1]}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    info = json.loads((out / "eval_info.json").read_text())
    group = info["per_group"]["dextac_syringe_30ml"]
    assert group["n_episodes"] == 2
    videos = list((out / "videos").rglob("*.mp4"))
    assert len(videos) == 2 and all(v.stat().st_size > 0 for v in videos)
    records = [json.loads(x) for f in (out / "dextac_outcomes").glob("*.jsonl") for x in f.read_text().splitlines()]
    assert sorted(r["seed"] for r in records) == [1000, 1001]  # lerobot-eval's default --seed, one per episode
    assert len({f.name for f in (out / "dextac_outcomes").glob("*.jsonl")}) == 2  # one file per worker

    from lerobot_dextac.scripts.report import report

    text, (summary,) = report([str(out)])
    assert summary["n_episodes"] == 2 and summary["controller"] == "force_cop"
    assert summary["success_rate_pc"] == pytest.approx(group["pc_success"])
    assert "30 mL F/P/S" in text

    # The same two seeds as two processes side by side (one seed each), merged: the same per-seed result.
    parts = [tmp_path / f"part{s}" for s in (1000, 1001)]
    base = [c for c in cmd if not c.startswith(("--eval.", "--output_dir"))] + ["--eval.n_episodes=1",
                                                                               "--eval.batch_size=1"]
    procs = [
        subprocess.Popen(
            base + [f"--seed={s}", f"--output_dir={p}"],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=env,
        )
        for s, p in zip((1000, 1001), parts, strict=False)
    ]
    for p in procs:
        assert p.wait(timeout=300) == 0, p.stderr.read()[-3000:]
    merge = subprocess.run(
        [
            str(Path(sys.executable).with_name("lerobot-dextac-merge-eval")),
            f"--parts=[{','.join(map(str, parts))}]",
            f"--output_dir={tmp_path / 'merged'}",
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert merge.returncode == 0, merge.stderr[-3000:]
    merged = json.loads((tmp_path / "merged" / "eval_info.json").read_text())
    assert merged["per_task"][0]["metrics"]["max_rewards"] == info["per_task"][0]["metrics"]["max_rewards"]
    assert merged["per_group"]["dextac_syringe_30ml"]["pc_success"] == group["pc_success"]
    by_seed = {r["seed"]: r for r in records}
    for r in (
        json.loads(x) for x in (tmp_path / "merged" / "dextac_outcomes" / "merged.jsonl").read_text().splitlines()
    ):
        assert (r["outcome"], r["first_action"]) == (by_seed[r["seed"]]["outcome"], by_seed[r["seed"]]["first_action"])
