"""Slow: whole episodes, the physics behind the paper's ablation."""

import numpy as np
import pytest

from lerobot_dextac.rollouts.episodes import replay_episode, run_teacher_episode
from lerobot_dextac.scripts.check import check_one
from lerobot_dextac.servo import ServoSettings
from lerobot_dextac.sim.outcome import SUCCESS
from lerobot_dextac.sim.syringe import syringe_spec
from lerobot_dextac.sim.world import SimConfig

STOP_TOLERANCE_M = 0.0005  # plunger travel may exceed the stroke by at most this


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
def test_plunger_never_passes_its_stop_under_the_hardest_push():
    """A hard stop: with the servos at their current limit (800 mA, the most the real hand allows) and
    the thumb's F_d tripled, or the thumb's servos driven past the taught end, the plunger stays within
    0.5 mm of its stroke (MuJoCo's default soft limit let it sink 3-5 mm past)."""
    cfg = SimConfig(syringe_ml=30, seed=0, render_images=False)
    demo = run_teacher_episode(cfg)
    strongest = SimConfig(syringe_ml=30, seed=0, render_images=False, servo=ServoSettings(goal_current_ma=800))
    stroke = syringe_spec(30).stroke_m
    hard_force = demo.actions.copy()
    hard_force[:, 11] *= 3.0
    overdrive = demo.actions.copy()
    half = len(overdrive) // 2
    overdrive[half:, 0:3] = overdrive[-1, 0:3] + 3.0 * (overdrive[-1, 0:3] - overdrive[half, 0:3])
    runs = {"teacher": demo.outcome,
            "force_cop, 800 mA, thumb F_d x3": replay_episode(strongest, hard_force, "force_cop").outcome,
            "position, 800 mA, thumb overdriven": replay_episode(strongest, overdrive, "position").outcome}
    for what, outcome in runs.items():
        assert outcome.plunger_fraction * stroke <= stroke + STOP_TOLERANCE_M, (what, outcome.plunger_fraction)
    assert runs["force_cop, 800 mA, thumb F_d x3"].plunger_fraction > 0.97  # it did reach the stop: the test pushed


@pytest.mark.slow
def test_check_rows_differ_only_where_the_modes_do():
    """(c) and (d) replay the same demonstration at the same pose; with eq. (10) off they would be one
    episode. Every row keeps the thumb's contact path and the deciding event."""
    row = check_one(30, 0)
    assert row["demo_seed"] == 10**6
    for key in "abcde":
        rec = row[key]
        assert rec["decided_by"] and len(rec["thumb_contact_offset_mm"]) > 0
        assert rec["plunger_fraction"] * syringe_spec(30).stroke_m <= syringe_spec(30).stroke_m + STOP_TOLERANCE_M
    same = check_one(30, 0, controller_overrides={"cop_gain": 0.0})
    assert same["c"]["thumb_contact_offset_mm"] == same["d"]["thumb_contact_offset_mm"]  # eq. (10) is all
    assert np.isfinite(row["d"]["thumb_max_offset_mm"])
