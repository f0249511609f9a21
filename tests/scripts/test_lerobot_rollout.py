"""LeRobot's own lerobot-rollout drives the simulated gex_dextac with dextac_act (lerobot_compat.rollout): the
policy's F_d and C_d reach the tactile controller (sync inference, base strategy), the episodic strategy records
all 20 channels, and RTC / DAgger are refused with a message naming lerobot-dextac-rollout."""

from __future__ import annotations

import logging
import sys

import numpy as np
import pytest
import torch
from dextac_policy_helpers import IMAGE_HW, TINY

ROBOT = ["--robot.type=gex_dextac", "--robot.mode=deployment", "--robot.controller.mode=force_cop",
         f"--robot.fixed_camera_hw=[{IMAGE_HW[0]},{IMAGE_HW[1]}]", f"--robot.tactile_hw=[{IMAGE_HW[0]},{IMAGE_HW[1]}]",
         "--device=cpu", "--play_sounds=false"]


def _lerobot_rollout(argv: list[str]) -> None:
    """The lerobot-rollout console script's entry point, in this process."""
    from lerobot.scripts import lerobot_rollout

    old = sys.argv
    sys.argv = ["lerobot-rollout", *argv]
    try:
        lerobot_rollout.main()
    finally:
        sys.argv = old


@pytest.fixture(scope="module")
def config_only_checkpoint(tmp_path_factory):
    """A dextac_act config.json: enough for lerobot-rollout to parse its flags (the refusals come before loading)."""
    from lerobot_dextac.policies.dextac_act import DextacActConfig

    out = tmp_path_factory.mktemp("config_only")
    DextacActConfig(**TINY)._save_pretrained(out)
    return out


@pytest.mark.parametrize("flags, names", [
    (["--strategy.type=base", "--inference.type=rtc", "--duration=1"], "--inference.type=rtc"),
    (["--strategy.type=dagger", "--teleop.type=gex_kinesthetic", "--dataset.repo_id=local/rollout_x",
      "--dataset.num_episodes=1", "--dataset.push_to_hub=false"], "--strategy.type=dagger"),
])
def test_rtc_and_dagger_are_refused_naming_our_tool(config_only_checkpoint, tmp_path, flags, names):
    from lerobot_dextac.lerobot_compat.rollout import DextacRolloutRefused

    with pytest.raises(DextacRolloutRefused, match="lerobot-dextac-rollout") as err:
        _lerobot_rollout([*ROBOT, f"--policy.path={config_only_checkpoint}", *flags])
    assert names in str(err.value)


def test_chunk_anchored_view_passes_the_sync_check_and_gives_the_same_actions():
    """The view LeRobot's sync engine gets is the same step inside (same cached anchor, same Δq), just not an
    instance of RelativeActionsProcessorStep, which LeRobot 0.6.1 refuses under sync inference."""
    from lerobot.processor import PolicyProcessorPipeline, RelativeActionsProcessorStep
    from lerobot.processor.converters import (
        batch_to_transition,
        policy_action_to_transition,
        transition_to_batch,
        transition_to_policy_action,
    )

    from lerobot_dextac.features import ACTION_KEYS, COP_KEYS, FORCE_KEYS
    from lerobot_dextac.lerobot_compat.rollout import ChunkAnchoredRelativeActions, with_chunk_anchored_relative_step
    from lerobot_dextac.policies.dextac_act.processor_dextac_act import DextacAbsoluteJointActionsStep

    def pipelines():
        rel = RelativeActionsProcessorStep(enabled=True, exclude_joints=[*FORCE_KEYS, *COP_KEYS],
                                           action_names=list(ACTION_KEYS))
        pre = PolicyProcessorPipeline(steps=[rel], to_transition=batch_to_transition, to_output=transition_to_batch)
        post = PolicyProcessorPipeline(steps=[DextacAbsoluteJointActionsStep(enabled=True, relative_step=rel)],
                                       to_transition=policy_action_to_transition,
                                       to_output=transition_to_policy_action)
        return pre, post

    pre, post = pipelines()
    view_pre, view_post = pipelines()
    view_pre = with_chunk_anchored_relative_step(view_pre, view_post)
    assert isinstance(view_pre.steps[0], ChunkAnchoredRelativeActions) and view_pre.steps[0].enabled
    assert not any(isinstance(s, RelativeActionsProcessorStep) and s.enabled for s in view_pre.steps)
    assert view_pre.get_config() == pre.get_config()
    gen = torch.Generator().manual_seed(0)
    for _ in range(3):
        state, delta = torch.randn(1, 20, generator=gen), torch.randn(1, 20, generator=gen)
        pre({"observation.state": state})
        view_pre({"observation.state": state})
        torch.testing.assert_close(view_post(delta.clone()), post(delta.clone()), rtol=0, atol=0)


@pytest.fixture(scope="module")
def tiny_checkpoint(tmp_path_factory):
    """An untrained tiny dextac_act on the synthetic dataset, saved as lerobot-train saves it."""
    from dextac_policy_helpers import save_tiny_checkpoint

    return save_tiny_checkpoint(tmp_path_factory.mktemp("rollout_ckpt"))


@pytest.mark.slow
def test_stock_lerobot_rollout_sends_the_policys_force_and_cop_to_the_controller(tiny_checkpoint, tmp_path,
                                                                                 monkeypatch):
    from lerobot.rollout.inference.sync import SyncInferenceEngine

    from lerobot_dextac.controller.tactile_controller import TactileController
    from lerobot_dextac.features import ACTION_KEYS, COP_SLICE, FORCE_SLICE
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig

    policy_actions, controller_actions = [], []
    get_action, step = SyncInferenceEngine.get_action, TactileController.step

    def recording_get_action(self, obs_frame):
        out = get_action(self, obs_frame)
        if out is not None:
            policy_actions.append(out.numpy().astype(np.float64))
        return out

    def recording_step(self, q_t, action, force_n, cop_mm):
        controller_actions.append(np.array(action, dtype=np.float64))
        return step(self, q_t, action, force_n, cop_mm)

    monkeypatch.setattr(SyncInferenceEngine, "get_action", recording_get_action)
    monkeypatch.setattr(TactileController, "step", recording_step)

    # Base strategy, sync inference: every policy action goes through send_action to the controller.
    # On the logger itself: lerobot-rollout's init_logging replaces the root logger's handlers (caplog's too).
    context_logger, seen = logging.getLogger("lerobot.rollout.context"), []
    handler = logging.Handler()
    handler.emit = lambda record: seen.append(record.getMessage())
    context_logger.addHandler(handler)
    try:
        _lerobot_rollout([*ROBOT, f"--policy.path={tiny_checkpoint}", "--strategy.type=base", "--duration=3"])
    finally:
        context_logger.removeHandler(handler)
    # LeRobot's action-order warning compares the 11 .pos keys it keeps with the policy's 20; the 20 reach the hand.
    assert seen and not [m for m in seen if "action_feature_names length" in m], seen
    n = len(policy_actions)
    assert n >= 1 and len(controller_actions) >= n  # wall-clock loop: few ticks on a loaded 2-core machine
    policy = np.stack(policy_actions)
    assert policy.shape[1] == len(ACTION_KEYS)
    assert np.abs(policy[:, FORCE_SLICE]).max() > 1e-3 and np.abs(policy[:, COP_SLICE]).max() > 1e-3
    cfg = GexDextacConfig()
    want_f = np.clip(policy[:, FORCE_SLICE], 0.0, cfg.max_force_n)
    cop = policy[:, COP_SLICE].reshape(n, 3, 2)
    radius = np.linalg.norm(cop, axis=-1, keepdims=True)
    want_c = (cop * np.where(radius > cfg.max_cop_mm, cfg.max_cop_mm / np.maximum(radius, 1e-12), 1.0)).reshape(n, 6)
    got = np.stack(controller_actions[:n])  # then the return to the initial pose (F_d 0, no-contact CoP)
    np.testing.assert_allclose(got[:, FORCE_SLICE], want_f, rtol=0, atol=1e-5)
    np.testing.assert_allclose(got[:, COP_SLICE], want_c, rtol=0, atol=1e-5)
    assert np.all(controller_actions[-1][FORCE_SLICE] == 0.0)  # the pose it returned to asks for no force

    # Episodic strategy: a dataset with all 20 action channels, as the policy gave them, each episode on its own
    # seed from the hand's start (the robot hears the strategy's "Recording episode N").
    from lerobot_dextac.robots.gex_dextac.sim_backend import SimHandBackend

    started, start_episode = [], SimHandBackend.start_episode

    def recording_start_episode(self, index):
        start_episode(self, index)
        started.append((index, self.seed, self.sim.n_steps))

    monkeypatch.setattr(SimHandBackend, "start_episode", recording_start_episode)
    policy_actions.clear()
    root = tmp_path / "rollout_ds"
    _lerobot_rollout([*ROBOT, f"--policy.path={tiny_checkpoint}", "--strategy.type=episodic",
                      "--dataset.repo_id=local/rollout_dextac", f"--dataset.root={root}", "--dataset.num_episodes=2",
                      "--dataset.episode_time_s=1", "--dataset.reset_time_s=0", "--dataset.push_to_hub=false",
                      "--dataset.video=false", "--dataset.single_task=grasp", "--robot.seed=1000"])
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    assert started == [(0, 1000, 0), (1, 1001, 0)]
    ds = LeRobotDataset("local/rollout_dextac", root=root)
    assert ds.num_episodes == 2 and ds.features["action"]["names"] == list(ACTION_KEYS)
    assert ds.features["observation.state"]["shape"] == (20,)
    actions = np.stack([ds[i]["action"].numpy() for i in range(len(ds))])
    np.testing.assert_allclose(actions, np.stack(policy_actions)[: len(ds)], rtol=0, atol=1e-5)
    first = [ds[int(i)]["observation.state"].numpy() for i in ds.meta.episodes["dataset_from_index"]]
    np.testing.assert_allclose(first[1][:11], first[0][:11], rtol=0, atol=1e-6)  # both from the open hand
