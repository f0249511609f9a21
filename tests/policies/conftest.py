"""Fixtures for the dextac_act tests: small synthetic LeRobotDatasets with the DexTac contract's
features (48x64 images, 3 episodes x 30 frames), written once per session in a tmp dir."""

from __future__ import annotations

import logging

import pytest
import torch
from dextac_policy_helpers import IMAGE_HW

from lerobot_dextac.features import FIXED_CAMERA, JOINT_KEYS, STATE_KEYS
from lerobot_dextac.policies.dextac_act.synthetic import make_synthetic_dextac_dataset

logging.getLogger("torchcodec").setLevel(logging.ERROR)


@pytest.fixture(scope="session")
def dextac_dataset(tmp_path_factory):
    return make_synthetic_dextac_dataset(tmp_path_factory.mktemp("ds") / "full", image_hw=IMAGE_HW)


@pytest.fixture(scope="session")
def dataset_without_force_cop(tmp_path_factory):
    """Action holds joint positions only (no F_d, C_d)."""
    return make_synthetic_dextac_dataset(
        tmp_path_factory.mktemp("ds") / "noforce", image_hw=IMAGE_HW, action_keys=JOINT_KEYS, n_episodes=1
    )


@pytest.fixture(scope="session")
def dataset_rgb_only(tmp_path_factory):
    """No tactile images recorded."""
    return make_synthetic_dextac_dataset(
        tmp_path_factory.mktemp("ds") / "rgbonly", image_hw=IMAGE_HW, cameras=(FIXED_CAMERA,), n_episodes=1
    )


@pytest.fixture(scope="session")
def dataset_small_images(tmp_path_factory):
    return make_synthetic_dextac_dataset(tmp_path_factory.mktemp("ds") / "small", image_hw=(32, 40), n_episodes=1)


@pytest.fixture(autouse=True)
def _fixed_seed():
    torch.manual_seed(0)
    assert len(STATE_KEYS) == 20
