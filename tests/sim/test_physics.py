"""Slow: whole episodes, the physics behind the paper's ablation."""

import pytest

from lerobot_dextac.sim.episodes import replay_episode, run_teacher_episode
from lerobot_dextac.sim.outcome import SUCCESS
from lerobot_dextac.sim.world import SimConfig


@pytest.mark.slow
@pytest.mark.parametrize("size", [20, 60])
def test_teacher_succeeds_and_position_replay_falls_short(size):
    cfg = SimConfig(syringe_ml=size, seed=0, render_images=False)
    demo = run_teacher_episode(cfg)
    assert demo.outcome.outcome == SUCCESS, demo.outcome
    assert demo.outcome.t_s < 15.0
    assert demo.actions.shape[1] == 20
    replay = replay_episode(cfg, demo.actions, "position")
    assert replay.outcome.outcome != SUCCESS, replay.outcome
