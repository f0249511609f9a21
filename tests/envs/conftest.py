"""Fixtures of the dextac_syringe env tests: one taught demo (30 mL, seed 0), small images."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest  # noqa: E402
from env_test_sizes import HW  # noqa: E402,F401  (the fixtures' size; tests import it from env_test_sizes)


@pytest.fixture(scope="session")
def demo():
    from lerobot_dextac.rollouts.episodes import run_teacher_episode
    from lerobot_dextac.sim.world import SimConfig

    result = run_teacher_episode(SimConfig(syringe_ml=30, seed=0, render_images=False))
    assert result.outcome.outcome == "success", result.outcome
    return result


@pytest.fixture
def make_env():
    from lerobot_dextac.envs.dextac_syringe_env import DextacSyringeEnv

    envs = []

    def _make(**kw):
        kw = {"fixed_camera_hw": HW, "tactile_hw": HW, **kw}
        env = DextacSyringeEnv(**kw)
        envs.append(env)
        return env

    yield _make
    for env in envs:
        env.close()
