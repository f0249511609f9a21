"""Slow: whole episodes, the physics behind the paper's ablation."""

import pytest

from lerobot_dextac.scripts.check import shifted_config
from lerobot_dextac.sim.episodes import replay_episode, run_teacher_episode
from lerobot_dextac.sim.outcome import PARTIAL, SUCCESS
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


@pytest.mark.slow
def test_cop_term_keeps_the_thumb_on_a_small_rest_where_force_alone_slips():
    """The check's (c)/(d) on one seed: the syringe 6 mm off the taught pose. On the 30 mL rest the
    eq. (9) push alone slides the thumb off; with eq. (10) it stays and the stroke completes. On the
    flatter 60 mL rest the push alone finishes (the paper's w/o-CoP trend over sizes)."""
    outcomes = {}
    for size in (30, 60):
        cfg = SimConfig(syringe_ml=size, seed=0, render_images=False)
        demo = run_teacher_episode(cfg)
        moved = shifted_config(cfg, 0.006)
        for mode in ("force", "force_cop"):
            outcomes[size, mode] = replay_episode(moved, demo.actions, mode).outcome
    assert outcomes[30, "force"].outcome == PARTIAL and "thumb slipped" in outcomes[30, "force"].reason
    assert outcomes[30, "force"].thumb_max_offset_mm > 6.5  # past the 30 mL rest's rim
    assert outcomes[30, "force_cop"].outcome == SUCCESS, outcomes[30, "force_cop"]
    assert outcomes[60, "force"].outcome == SUCCESS, outcomes[60, "force"]
