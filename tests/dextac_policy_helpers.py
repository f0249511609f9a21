"""Shared helpers of the dextac_act tests: a tiny network, its batches and a saved tiny checkpoint."""

from __future__ import annotations

import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import make_policy, make_pre_post_processors

from lerobot_dextac.policies.dextac_act import DextacActConfig

IMAGE_HW = (48, 64)

# Network sizes small enough for 2 CPU cores; the ResNet-18 stays (it is the paper's backbone).
TINY = dict(
    dim_model=32,
    n_heads=2,
    dim_feedforward=64,
    n_encoder_layers=1,
    n_vae_encoder_layers=1,
    latent_dim=8,
    chunk_size=8,
    n_action_steps=8,
    image_hw=IMAGE_HW,
    pretrained_backbone_weights=None,
    device="cpu",
    compile_inference=False,  # tens of seconds per policy; one test compiles
)


def build(dataset, **overrides):
    """Policy + processors through LeRobot's factory, exactly as lerobot-train builds them."""
    cfg = DextacActConfig(**{**TINY, **overrides})
    policy = make_policy(cfg, ds_meta=dataset.meta)
    pre, post = make_pre_post_processors(cfg, dataset_stats=dataset.meta.stats)
    return policy, pre, post


def training_dataset(dataset, cfg) -> LeRobotDataset:
    return LeRobotDataset(
        dataset.repo_id, root=dataset.root, delta_timestamps=resolve_delta_timestamps(cfg, dataset.meta)
    )


def first_batch(dataset, cfg, batch_size=4, shuffle=False, seed=0):
    loader = torch.utils.data.DataLoader(
        training_dataset(dataset, cfg),
        batch_size=batch_size,
        shuffle=shuffle,
        generator=torch.Generator().manual_seed(seed),
    )
    return next(iter(loader))


def save_tiny_checkpoint(root, train_steps: int = 0, seed: int = 0):
    """A TINY dextac_act on a synthetic dataset under ``root``, trained ``train_steps`` steps at batch 4 (0:
    untrained), saved as lerobot-train saves it; returns its ``pretrained_model`` folder."""
    from lerobot_dextac.policies.dextac_act.synthetic import make_synthetic_dextac_dataset

    ds = make_synthetic_dextac_dataset(root / "ds", image_hw=IMAGE_HW)
    torch.manual_seed(seed)
    policy, pre, post = build(ds)
    train(policy, pre, ds, train_steps, seed)
    out = root / "pretrained_model"
    policy.save_pretrained(out)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return out


def train(policy, pre, dataset, steps: int, seed: int = 0) -> None:
    """``steps`` AdamW steps (lr 1e-3) on shuffled batches of 4, in the order ``seed`` gives."""
    if steps <= 0:
        return
    loader = torch.utils.data.DataLoader(training_dataset(dataset, policy.config), batch_size=4, shuffle=True,
                                         generator=torch.Generator().manual_seed(seed))
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    policy.train()
    for _, batch in zip(range(steps), loader, strict=False):
        loss, _ = policy.forward(pre(batch))
        opt.zero_grad()
        loss.backward()
        opt.step()
