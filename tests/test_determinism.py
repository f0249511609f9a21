"""Bit-identical per seed on CPU: taught demonstrations and a few training steps (lerobot-eval:
tests/envs/test_eval_episode_independence.py). A run that cannot be repeated cannot be debugged, and the
experiment suite's reuse of finished stages assumes it."""

from __future__ import annotations

import numpy as np
import pytest
import torch

pytestmark = pytest.mark.slow
HW = (24, 32)


def test_demonstrations_are_bit_identical_per_seed(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.recording.demos import record_size

    frames = []
    for name, seed in (("a", 5), ("b", 5), ("c", 6)):
        record_size(30, 2, tmp_path / name, f"local/{name}", image_hw=HW, seed=seed, max_frames=12)
        ds = LeRobotDataset(f"local/{name}", root=tmp_path / name)
        frames.append({k: np.stack([np.asarray(ds[i][k]) for i in range(len(ds))])
                       for k in ("observation.state", "action", "observation.images.thumb_tactile_left")})
    for key in frames[0]:
        np.testing.assert_array_equal(frames[0][key], frames[1][key], err_msg=key)
    assert not np.array_equal(frames[0]["observation.state"], frames[2]["observation.state"])  # the seed matters


def _train(dataset, steps: int, seed: int) -> dict[str, torch.Tensor]:
    from lerobot.datasets.factory import resolve_delta_timestamps
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.policies.factory import make_policy, make_pre_post_processors

    from lerobot_dextac.policies.dextac_act import DextacActConfig

    torch.manual_seed(seed)
    cfg = DextacActConfig(dim_model=32, n_heads=2, dim_feedforward=64, n_encoder_layers=1, n_vae_encoder_layers=1,
                          latent_dim=8, chunk_size=8, n_action_steps=8, image_hw=HW,
                          pretrained_backbone_weights=None, device="cpu", compile_inference=False)
    policy = make_policy(cfg, ds_meta=dataset.meta)
    pre, _ = make_pre_post_processors(cfg, dataset_stats=dataset.meta.stats)
    data = LeRobotDataset(
        dataset.repo_id, root=dataset.root, delta_timestamps=resolve_delta_timestamps(cfg, dataset.meta)
    )
    loader = torch.utils.data.DataLoader(
        data, batch_size=4, shuffle=True, generator=torch.Generator().manual_seed(seed)
    )
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    policy.train()
    for _, batch in zip(range(steps), loader, strict=False):
        loss, _ = policy.forward(pre(batch))
        opt.zero_grad()
        loss.backward()
        opt.step()
    return {k: v.detach().clone() for k, v in policy.state_dict().items()}


def test_training_steps_are_bit_identical_per_seed(tmp_path):
    from lerobot_dextac.policies.dextac_act.synthetic import make_synthetic_dextac_dataset

    ds = make_synthetic_dextac_dataset(tmp_path / "ds", image_hw=HW)
    a, b, c = _train(ds, 3, seed=0), _train(ds, 3, seed=0), _train(ds, 3, seed=1)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert any(not torch.equal(a[k], c[k]) for k in a if a[k].is_floating_point())
