"""lerobot-train dextac_act on two processes (CPU, gloo) gives what one process gives on the same global
batch: DDP over the plugin's additions (inference copy, swapped layer classes, target stats written at
construction) stays one model.

The launcher is PyTorch's ``torchrun`` with ``ACCELERATE_USE_CPU=1`` (accelerate then picks MULTI_CPU and
gloo): ``accelerate launch`` starts several CPU processes only through mpirun. On GPUs the same run is
``accelerate launch --multi_gpu --num_processes N -m lerobot.scripts.lerobot_train ...``.
"""

from __future__ import annotations

import os
import re
import subprocess
import sys

import numpy as np
import pytest
from test_dextac_act_cli import CONFIG_DIR, TINY_ARGS

STEPS = 3
LR = 1e-4  # dextac_act's optimizer preset (Adam moves a weight by at most about lr per step)


def _train(dataset, out_dir, n_proc: int, batch_size: int, tmp_path) -> list[tuple[float, float]]:
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "hf_home"),
           "OMP_NUM_THREADS": "1", "ACCELERATE_USE_CPU": "1"}
    launcher = [sys.executable, "-m", "torch.distributed.run", "--standalone", f"--nproc_per_node={n_proc}"]
    args = [
        "-m", "lerobot.scripts.lerobot_train", f"--config_path={CONFIG_DIR / 'dextac_act.yaml'}",
        "--policy.type=dextac_act", f"--dataset.repo_id={dataset.repo_id}", f"--dataset.root={dataset.root}",
        "--policy.push_to_hub=false", "--policy.device=cpu", f"--batch_size={batch_size}", "--num_workers=0",
        "--log_freq=1", "--wandb.enable=false", f"--steps={STEPS}", f"--save_freq={STEPS}", "--seed=1000",
        f"--output_dir={out_dir}",
        *[a for a in TINY_ARGS if "chunk_size" not in a and "n_action_steps" not in a],
        # Exact comparison: no sampling noise (VAE, dropout), float32, and chunks of one action so every
        # rank has as many unpadded targets as the other (the masked L1 is a mean per rank, and DDP
        # averages the ranks: with padding the two runs weight padded chunks differently).
        "--policy.chunk_size=1", "--policy.n_action_steps=1", "--policy.use_vae=false", "--policy.dropout=0",
        "--policy.cpu_bf16_autocast=false",
    ]
    cmd = (launcher if n_proc > 1 else [sys.executable]) + args
    proc = _run_once_more_if_it_hangs(cmd, env)
    log = proc.stdout + proc.stderr
    assert proc.returncode == 0, log[-6000:]
    found = re.findall(r"step:(\d+) .*?loss:([0-9.]+) grdn:([0-9.]+)", log)
    assert [int(s) for s, _, _ in found] == list(range(1, STEPS + 1)), log[-3000:]
    return [(float(loss), float(grad)) for _, loss, grad in found]


def _run_once_more_if_it_hangs(cmd: list[str], env: dict) -> subprocess.CompletedProcess:
    """The run, started a second time if the first hangs. Once in a full CI run on 2 loaded cores, the
    two-rank run kept one rank waiting on a futex with the other gone, until the 900 s timeout; alone it
    takes about 30 s. A hang twice in a row fails with both runs' output."""
    logs = []
    for _ in range(2):
        try:
            return subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=300)
        except subprocess.TimeoutExpired as err:
            streams = (err.stdout, err.stderr)
            parts = [p.decode(errors="replace") if isinstance(p, bytes) else (p or "") for p in streams]
            logs.append("".join(parts))
    pytest.fail("lerobot-train hung twice (300 s each); the ends of their logs:\n" + "\n---\n".join(
        log[-3000:] for log in logs))


def _weights(out_dir) -> dict:
    from safetensors.numpy import load_file

    return load_file(out_dir / "checkpoints" / f"{STEPS:06d}" / "pretrained_model" / "model.safetensors")


@pytest.mark.slow
def test_two_processes_train_like_one(dextac_dataset, tmp_path):
    n = len(dextac_dataset)
    assert n % 2 == 0
    # The whole dataset in every step: one process with batch n, two with n/2 each.
    one = _train(dextac_dataset, tmp_path / "one", 1, n, tmp_path)
    two = _train(dextac_dataset, tmp_path / "two", 2, n // 2, tmp_path)
    # Loss and the norm of the all-reduced gradient, step by step (a rank training on its own half alone
    # gives a different gradient norm at step 1).
    np.testing.assert_allclose(np.array(two), np.array(one), rtol=2e-3)
    a, b = _weights(tmp_path / "one"), _weights(tmp_path / "two")
    assert a.keys() == b.keys()
    diff = np.concatenate([np.abs(a[k].astype(np.float64) - b[k]).ravel() for k in a])
    # Nearly every weight equal to float32 noise; the few Adam moves by ~lr where a gradient is ~0 and
    # its sign is noise.
    assert np.quantile(diff, 0.99) < 1e-6, np.quantile(diff, 0.99)
    assert diff.max() < STEPS * LR * 1.5, diff.max()
