"""End to end through LeRobot's CLI: lerobot-train --policy.type=dextac_act on a generated dataset,
offline, then --policy.path reload (fine-tuning and inference) with identical actions."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from dextac_policy_helpers import first_batch
from lerobot.policies.factory import make_pre_post_processors

from lerobot_dextac.policies.dextac_act import DextacActPolicy

TRAIN = [sys.executable, "-m", "lerobot.scripts.lerobot_train"]
CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs" / "policy"
TINY_ARGS = [
    "--policy.image_hw=[48,64]",
    "--policy.dim_model=32",
    "--policy.dim_feedforward=64",
    "--policy.n_heads=2",
    "--policy.chunk_size=8",
    "--policy.n_action_steps=8",
    "--policy.n_encoder_layers=1",
    "--policy.n_vae_encoder_layers=1",
    "--policy.compile_inference=false",
]


def _run(args, tmp_path):
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "hf_home")}
    proc = subprocess.run(TRAIN + args, capture_output=True, text=True, env=env, timeout=600)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-5000:]
    return proc.stdout + proc.stderr


@pytest.mark.slow
def test_lerobot_train_then_policy_path_reload(dextac_dataset, tmp_path):
    common = [
        f"--dataset.repo_id={dextac_dataset.repo_id}",
        f"--dataset.root={dextac_dataset.root}",
        "--policy.push_to_hub=false",
        "--policy.device=cpu",
        "--batch_size=4",
        "--num_workers=0",
        "--log_freq=1",
        "--wandb.enable=false",
    ]
    out_dir = tmp_path / "train"
    log = _run(
        [f"--config_path={CONFIG_DIR / 'dextac_act.yaml'}", "--policy.type=dextac_act", *common, *TINY_ARGS,
         "--steps=3", "--save_freq=3", f"--output_dir={out_dir}"],
        tmp_path,
    )
    assert "step:3" in log and "l1_force" in log
    assert "not in the local torch cache" in log or "initialized from cached" in log  # one clear line
    ckpt = out_dir / "checkpoints" / "000003" / "pretrained_model"
    assert (ckpt / "model.safetensors").is_file()

    # Fine-tuning from the checkpoint through the CLI.
    log = _run(
        [f"--policy.path={ckpt}", *common, "--steps=1", "--save_freq=1", f"--output_dir={tmp_path / 'ft'}"],
        tmp_path,
    )
    assert "step:1" in log

    # Reloaded twice, the checkpoint gives identical actions for identical inputs.
    actions = []
    for _ in range(2):
        policy = DextacActPolicy.from_pretrained(ckpt)
        pre, post = make_pre_post_processors(policy.config, pretrained_path=str(ckpt))
        batch = first_batch(dextac_dataset, policy.config, batch_size=2)
        obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
        actions.append(post(policy.predict_action_chunk(pre(obs))))
    torch.testing.assert_close(actions[0], actions[1], atol=0, rtol=0)
    assert actions[0].shape == (2, 8, 20)
