"""Shared helpers of the dextac_act tests."""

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
