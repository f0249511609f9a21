"""Δq representation: datasets keep absolute joint positions, the policy trains on Δq."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from dextac_policy_helpers import build, first_batch
from lerobot.lerobot_types import TransitionKey
from lerobot.processor.converters import create_transition
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_dextac.features import COP_SLICE, FORCE_SLICE, JOINT_SLICE
from lerobot_dextac.policies.dextac_act.processor_dextac_act import (
    DEXTAC_ACTION_STATS_MARKER,
    compute_chunk_action_stats,
    load_state_action_episodes,
)
from lerobot_dextac.tactile.biotip import COP_MIN_FORCE_N


def _brute_force_chunk_targets(state, action, episodes, chunk_size, mask):
    """Every training target a_{t+k} - mask * s_t, frame by frame and offset by offset (an oracle
    independent of the vectorised production code)."""
    rows = []
    for t in range(len(action)):
        for k in range(chunk_size):
            if t + k < len(action) and episodes[t + k] == episodes[t]:
                rows.append(action[t + k] - mask * state[t, : action.shape[1]])
    return np.array(rows)


def test_chunk_action_stats_by_hand():
    """Two episodes (3 and 2 frames), chunk 2, the first dim relative: targets written out by hand."""
    state = np.array([[1.0, 0.0], [2.0, 0.0], [4.0, 0.0], [10.0, 0.0], [20.0, 0.0]])
    action = np.array([[2.0, 1.0], [4.0, 2.0], [4.0, 3.0], [20.0, 4.0], [20.0, 5.0]])
    episodes = np.array([0, 0, 0, 1, 1])
    # t=0: a0-s0=1, a1-s0=3; t=1: a1-s1=2, a2-s1=2; t=2: a2-s2=0; t=3: a3-s3=10, a4-s3=10; t=4: a4-s4=0.
    rel = np.array([1, 3, 2, 2, 0, 10, 10, 0], dtype=float)
    absolute = np.array([1, 2, 2, 3, 3, 4, 5, 5], dtype=float)  # second dim: a_{t+k} as it is
    stats = compute_chunk_action_stats(state, action, episodes, 2, np.array([1.0, 0.0]))
    np.testing.assert_allclose(stats["mean"], [28 / 8, 25 / 8])
    np.testing.assert_allclose(stats["std"], [rel.std(), absolute.std()])
    np.testing.assert_allclose(stats["min"], [0, 1])
    np.testing.assert_allclose(stats["max"], [10, 5])
    assert int(stats["count"][0]) == 8


def test_action_stats_are_delta_q_stats(dextac_dataset):
    policy, pre, _ = build(dextac_dataset, action_scale="per_dim")
    norm = next(s for s in pre.steps if type(s).__name__ == "NormalizerProcessorStep")
    action_stats = {k: np.asarray(v) for k, v in norm.stats[ACTION].items()}
    assert DEXTAC_ACTION_STATS_MARKER in action_stats
    state, action, episodes = load_state_action_episodes(dextac_dataset.root)
    mask = np.zeros(20)
    mask[JOINT_SLICE] = 1
    expected = _brute_force_chunk_targets(state, action, episodes, policy.config.chunk_size, mask)
    # A CoP dim counts only targets whose finger touches (F >= the CoP floor), as the loss does.
    for d in range(20):
        rows = expected[:, d]
        if COP_SLICE.start <= d:
            finger = (d - COP_SLICE.start) // 2
            rows = rows[expected[:, FORCE_SLICE.start + finger] >= COP_MIN_FORCE_N]
            assert 0 < len(rows) < len(expected)  # the demos have frames with and without contact
        np.testing.assert_allclose(action_stats["mean"][d], rows.mean(), rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(action_stats["std"][d], rows.std(), rtol=1e-4, atol=1e-6)
        np.testing.assert_allclose(action_stats["min"][d], rows.min(), rtol=1e-5, atol=1e-6)
        np.testing.assert_allclose(action_stats["max"][d], rows.max(), rtol=1e-5, atol=1e-6)
    # Δq is small next to the absolute joint positions of the dataset's own stats.
    absolute_mean = action[:, JOINT_SLICE].mean(0)
    # lerobot-train passes dataset.meta.stats to the processors (also when fine-tuning from
    # --policy.path): the policy has put its target stats there.
    assert DEXTAC_ACTION_STATS_MARKER in dextac_dataset.meta.stats[ACTION]
    assert np.abs(action_stats["mean"][JOINT_SLICE]).max() < 0.5 * np.abs(absolute_mean).min()
    # Force / CoP stay absolute (measured values).
    np.testing.assert_allclose(action_stats["mean"][FORCE_SLICE], action[:, FORCE_SLICE].mean(0), rtol=0.2)


def test_group_scale_pools_std(dextac_dataset):
    _, pre, _ = build(dextac_dataset, action_scale="group")
    norm = next(s for s in pre.steps if type(s).__name__ == "NormalizerProcessorStep")
    std = np.asarray(norm.stats[ACTION]["std"])
    for sl in (JOINT_SLICE, FORCE_SLICE, COP_SLICE):
        assert np.allclose(std[sl], std[sl][0])


def test_preprocessor_makes_delta_q_and_postprocessor_undoes_it(dextac_dataset):
    policy, pre, post = build(dextac_dataset)
    batch = first_batch(dextac_dataset, policy.config)
    q_t = batch[OBS_STATE][:, JOINT_SLICE].clone()
    absolute = batch[ACTION].clone()
    processed = pre(dict(batch))
    # The training target, unnormalized, is Δq = q_action - q_t for the joints, F/CoP as measured.
    unnormalize = next(s for s in post.steps if type(s).__name__ == "UnnormalizerProcessorStep")
    target = unnormalize(create_transition(action=processed[ACTION]))[TransitionKey.ACTION]
    torch.testing.assert_close(
        target[..., JOINT_SLICE], absolute[..., JOINT_SLICE] - q_t[:, None, :], atol=1e-4, rtol=1e-4
    )
    torch.testing.assert_close(target[..., FORCE_SLICE], absolute[..., FORCE_SLICE], atol=1e-4, rtol=1e-4)
    # The full postprocessor gives the dataset's absolute joint positions back.
    torch.testing.assert_close(post(processed[ACTION]), absolute, atol=1e-4, rtol=1e-4)


def test_per_tick_actions_keep_the_anchor_of_their_chunk(dextac_dataset):
    """select_action hands out one action per tick; each must be anchored at the joint angles of the
    tick that predicted its chunk, not at the current ones."""
    policy, pre, post = build(dextac_dataset, n_action_steps=4)
    batch = first_batch(dextac_dataset, policy.config, batch_size=1)
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    policy.reset()
    pre.reset()
    post.reset()
    outputs, anchors = [], []
    for tick in range(6):
        tick_obs = dict(obs)
        tick_obs[OBS_STATE] = obs[OBS_STATE].clone()
        tick_obs[OBS_STATE][:, JOINT_SLICE] += 0.1 * tick  # the hand moves
        anchors.append(tick_obs[OBS_STATE][:, JOINT_SLICE])
        outputs.append(post(policy.select_action(pre(tick_obs))))
    # Ticks 0-3 consume chunk 0 (anchor tick 0), ticks 4-5 chunk 1 (anchor tick 4). Re-run the two
    # chunks in one piece to get the reference.
    with torch.no_grad():
        ref = []
        for start in (0, 4):
            tick_obs = dict(obs)
            tick_obs[OBS_STATE] = obs[OBS_STATE].clone()
            tick_obs[OBS_STATE][:, JOINT_SLICE] += 0.1 * start
            ref.append(post(policy.predict_action_chunk(pre(tick_obs))))
    for tick, out in enumerate(outputs):
        chunk, k = (0, tick) if tick < 4 else (1, tick - 4)
        torch.testing.assert_close(out, ref[chunk][:, k], atol=1e-5, rtol=1e-5)
    # A per-tick re-anchoring would have shifted tick 3 by 0.3 rad.
    assert not torch.allclose(outputs[3][:, JOINT_SLICE], ref[0][:, 3, JOINT_SLICE] + 0.3, atol=1e-3)


def _moved(obs, q_offset):
    out = dict(obs)
    out[OBS_STATE] = obs[OBS_STATE].clone()
    out[OBS_STATE][:, JOINT_SLICE] += q_offset
    return out


def test_a_new_episode_is_anchored_at_its_own_joints_when_only_the_policy_is_reset(dextac_dataset):
    """lerobot-eval resets the policy before each batch and never the processors: the first action of
    the next episode must be anchored at that episode's joints, whatever tick the last one ended on."""
    policy, pre, post = build(dextac_dataset, n_action_steps=4)
    batch = first_batch(dextac_dataset, policy.config, batch_size=1)
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    policy.reset(), pre.reset(), post.reset()
    for tick in range(3):  # episode 1 ends mid-chunk (3 of 4 actions used)
        post(policy.select_action(pre(_moved(obs, 0.2 * tick))))
    policy.reset()  # as lerobot-eval does; pre/post are not reset
    episode_2 = _moved(obs, -0.5)
    first = post(policy.select_action(pre(episode_2)))
    with torch.no_grad():
        ref = post(policy.predict_action_chunk(pre(episode_2)))[:, 0]
    torch.testing.assert_close(first, ref, atol=1e-5, rtol=1e-5)


def test_sliced_chunks_are_anchored_at_their_observation(dextac_dataset):
    """LeRobot's async policy server postprocesses a chunk action by action right after preprocessing its
    observation; those untagged actions take that observation's joints, and a previous tagged chunk's
    anchor does not leak into them."""
    policy, pre, post = build(dextac_dataset, n_action_steps=4)
    batch = first_batch(dextac_dataset, policy.config, batch_size=1)
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    post(policy.select_action(pre(_moved(obs, 0.3))))  # a tagged chunk first
    with torch.no_grad():
        chunk = policy.predict_action_chunk(pre(obs))
    whole = post(chunk)
    for i in range(chunk.shape[1]):
        torch.testing.assert_close(post(chunk[:, i, :]), whole[:, i], atol=1e-5, rtol=1e-5)


def test_postprocessor_saved_before_chunk_ids_is_refused_with_a_message():
    from lerobot_dextac.policies.dextac_act.processor_dextac_act import DextacAbsoluteJointActionsStep

    with pytest.raises(ValueError, match=r"older lerobot_dextac \(chunk_period=100\).*leaked"):
        DextacAbsoluteJointActionsStep(enabled=True, chunk_period=100)


def test_temporal_ensembling_of_relative_chunks_is_explicit(dextac_dataset):
    from lerobot_dextac.policies.dextac_act import DextacActionScheduler

    policy, pre, post = build(dextac_dataset, n_action_steps=1, temporal_ensemble_coeff=0.01)
    batch = first_batch(dextac_dataset, policy.config, batch_size=1)
    obs = {k: v for k, v in batch.items() if k.startswith("observation.")}
    with pytest.raises(NotImplementedError, match="DextacActionScheduler"):
        policy.select_action(pre(obs))
    scheduler = DextacActionScheduler(policy, pre, post)
    first = scheduler.step(obs)
    assert first.shape == (1, 20)
    # First tick of an ensemble = first action of the absolute chunk.
    scheduler.reset()
    chunk = scheduler.predict_chunk(obs)
    torch.testing.assert_close(first, chunk[:, 0], atol=1e-5, rtol=1e-5)


def test_cop_loss_skips_frames_without_contact(dextac_dataset):
    """The preprocessor marks the CoP targets of frames whose taught force is below the CoP floor; the L1 of
    eq. 5 ignores them: changing such a target leaves the loss as it was, changing a counted one does not."""
    from lerobot_dextac.policies.dextac_act.processor_dextac_act import TARGET_MASK_KEY

    policy, pre, _ = build(dextac_dataset)
    batch = first_batch(dextac_dataset, policy.config, batch_size=8, shuffle=True, seed=1)
    processed = pre(dict(batch))
    mask = processed[TARGET_MASK_KEY]
    force = batch[ACTION][..., FORCE_SLICE]
    torch.testing.assert_close(mask[..., COP_SLICE][..., ::2], force >= COP_MIN_FORCE_N)
    assert mask[..., : COP_SLICE.start].all()
    off, on = ~mask[..., COP_SLICE], mask[..., COP_SLICE]
    assert off.any() and on.any(), "the batch should hold frames with and without contact"
    policy.eval()  # no dropout: the same weights give the same loss

    def loss_with(cop_change):
        b = dict(processed)
        b[ACTION] = processed[ACTION].clone()
        b[ACTION][..., COP_SLICE] += cop_change
        torch.manual_seed(0)  # the VAE's sample
        return policy.forward(b)[1]["l1_cop"]

    base = loss_with(0.0)
    assert loss_with(100.0 * off) == pytest.approx(base, rel=1e-6)
    assert loss_with(100.0 * on) > base + 1.0
