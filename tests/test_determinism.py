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
    from dextac_policy_helpers import build, train

    torch.manual_seed(seed)
    policy, pre, _ = build(dataset, image_hw=HW)
    train(policy, pre, dataset, steps, seed)
    return {k: v.detach().clone() for k, v in policy.state_dict().items()}


def test_training_steps_are_bit_identical_per_seed(tmp_path):
    from lerobot_dextac.policies.dextac_act.synthetic import make_synthetic_dextac_dataset

    ds = make_synthetic_dextac_dataset(tmp_path / "ds", image_hw=HW)
    a, b, c = _train(ds, 3, seed=0), _train(ds, 3, seed=0), _train(ds, 3, seed=1)
    assert a.keys() == b.keys()
    for k in a:
        assert torch.equal(a[k], b[k]), k
    assert any(not torch.equal(a[k], c[k]) for k in a if a[k].is_floating_point())
