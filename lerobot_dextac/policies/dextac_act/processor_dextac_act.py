"""Processors of ``dextac_act``: the dataset keeps absolute taught joint positions; the policy
trains on Δq = q_action - q_t (q_t: joint angles of the observation the chunk is predicted from).

Pre:  rename -> batch -> Δq (LeRobot's RelativeActionsProcessorStep, joints only) -> CoP target mask
      (training only) -> device -> normalize (action stats are Δq/F/CoP stats computed here from the dataset,
      group-pooled).
Post: chunk id -> unnormalize -> absolute joint positions (anchored at the chunk's observation, see
      chunk_tag) -> cpu.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch
from lerobot.lerobot_types import EnvTransition, TransitionKey
from lerobot.processor import (
    AbsoluteActionsProcessorStep,
    ProcessorStep,
    ProcessorStepRegistry,
    RelativeActionsProcessorStep,
)
from lerobot.processor.factory import make_default_policy_processor_steps, make_policy_processor_pipelines
from lerobot.processor.relative_action_processor import to_absolute_actions
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_dextac.features import ACTION_KEYS, COP_SLICE, FORCE_SLICE, JOINT_SLICE
from lerobot_dextac.tactile.biotip import cop_is_valid

from .chunk_tag import chunk_id_of
from .configuration_dextac_act import DextacActConfig, DextacFeatureError

logger = logging.getLogger(__name__)

# Key in stats[ACTION] saying the action stats describe the policy's [Δq, F, CoP] targets (not
# absolute q); its value is the config signature they were computed for.
DEXTAC_ACTION_STATS_MARKER = "dextac_relative_chunk"
# Complementary-data key of a per-tick action's chunk id inside the postprocessor.
CHUNK_ID_KEY = "dextac_chunk_id"
# Batch key of the training targets' mask (B, chunk, 20), bool: False on the CoP dims of frames without contact.
TARGET_MASK_KEY = "dextac_target_mask"


def load_state_action_episodes(dataset_root: str | Path) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(state (N, 20), action (N, 20), episode_index (N,)) of a LeRobotDataset v3 on disk, frame order."""
    import pyarrow.dataset as pads

    data_dir = Path(dataset_root) / "data"
    if not data_dir.is_dir():
        raise DextacFeatureError(f"no data/ folder under dataset root {dataset_root}")
    table = pads.dataset(str(data_dir), format="parquet").to_table(
        columns=[OBS_STATE, ACTION, "episode_index", "index"]
    )
    order = np.argsort(table.column("index").to_numpy())
    state = np.stack(table.column(OBS_STATE).to_numpy(zero_copy_only=False)).astype(np.float64)[order]
    action = np.stack(table.column(ACTION).to_numpy(zero_copy_only=False)).astype(np.float64)[order]
    episodes = table.column("episode_index").to_numpy()[order]
    return state, action, episodes


def cop_target_mask(action: np.ndarray | torch.Tensor):
    """(..., 20) bool: True where a target dim counts, i.e. everywhere but the CoP dims of a finger whose
    target force says no contact (its CoP is the defined NO_CONTACT_COP_MM, not a location:
    tactile.biotip.cop_is_valid). Works on numpy arrays and tensors of [q|Δq, F, CoP] rows."""
    if isinstance(action, torch.Tensor):  # the preprocessor's CPU batch, before the device step
        return torch.from_numpy(cop_target_mask(action.detach().cpu().numpy())).to(action.device)
    cop_ok = np.repeat(cop_is_valid(action[..., FORCE_SLICE]), 2, axis=-1)
    return np.concatenate([np.ones(action.shape[:-1] + (COP_SLICE.start,), bool), cop_ok], axis=-1)


def compute_chunk_action_stats(
    state: np.ndarray,
    action: np.ndarray,
    episodes: np.ndarray,
    chunk_size: int,
    relative_mask: np.ndarray,
) -> dict[str, np.ndarray]:
    """Mean/std/min/max of the training targets a_{t+k} - mask * s_t over every frame t and chunk
    offset k < chunk_size that stays inside t's episode (short episodes included); a CoP dim only over
    the targets whose CoP is valid (:func:`cop_target_mask`), as the loss counts them."""
    n, dim = action.shape
    offset = state[:, :dim] * relative_mask[None, :]
    counts = cop_target_mask(action) if dim == len(ACTION_KEYS) else np.ones_like(action, dtype=bool)
    total = np.zeros(dim)
    total_sq = np.zeros(dim)
    n_dim = np.zeros(dim)
    lo = np.full(dim, np.inf)
    hi = np.full(dim, -np.inf)
    count = 0
    for k in range(min(chunk_size, n)):
        same_episode = episodes[k:] == episodes[: n - k]
        if not same_episode.any():
            continue
        target = (action[k:] - offset[: n - k])[same_episode]
        w = counts[k:][same_episode]
        total += np.where(w, target, 0.0).sum(0)
        total_sq += np.where(w, target**2, 0.0).sum(0)
        n_dim += w.sum(0)
        lo = np.minimum(lo, np.where(w, target, np.inf).min(0))
        hi = np.maximum(hi, np.where(w, target, -np.inf).max(0))
        count += len(target)
    if count == 0:
        raise DextacFeatureError("dataset has no frames: cannot compute action statistics")
    # A CoP dim with no valid frame (a finger that never touched): mean 0, std 0 (pooled with its group).
    none = n_dim == 0
    mean = np.where(none, 0.0, total / np.maximum(n_dim, 1))
    std = np.sqrt(np.maximum(np.where(none, 0.0, total_sq / np.maximum(n_dim, 1) - mean**2), 0.0))
    lo, hi = np.where(none, 0.0, lo), np.where(none, 0.0, hi)
    return {"mean": mean, "std": std, "min": lo, "max": hi, "count": np.array([count])}


def pool_group_scale(stats: dict[str, np.ndarray], group_slices: dict[str, slice]) -> dict[str, np.ndarray]:
    """Replace each group's per-dim std by the group's pooled std sqrt(mean_i std_i^2) (means stay
    per dim): a finger that rarely touches keeps the scale of the others instead of ~0."""
    std = stats["std"].copy()
    for sl in group_slices.values():
        std[sl] = np.sqrt(np.mean(std[sl] ** 2))
    return {**stats, "std": std}


def _stats_signature(config: DextacActConfig) -> np.ndarray:
    """What the target stats depend on: chunk size, relative joints, scale mode."""
    return np.array(
        [config.chunk_size, float(config.delta_q_actions), float(config.action_scale == "group")],
        np.float32,
    )


def dextac_action_stats(
    config: DextacActConfig,
    dataset_stats: dict[str, dict[str, Any]] | None,
    dataset_meta: Any | None,
) -> dict[str, dict[str, Any]] | None:
    """Dataset stats with stats[ACTION] replaced by those of the policy's targets ([Δq, F, CoP] per
    chunk) and, for ``action_scale='group'``, group-pooled scales."""
    if dataset_stats is None and dataset_meta is None:
        return None
    stats = {k: dict(v) for k, v in (dataset_stats or getattr(dataset_meta, "stats", None) or {}).items()}
    signature = _stats_signature(config)
    if ACTION in stats and DEXTAC_ACTION_STATS_MARKER in stats[ACTION]:
        if np.array_equal(np.asarray(stats[ACTION][DEXTAC_ACTION_STATS_MARKER]), signature):
            return stats  # already this config's target stats (e.g. set by the policy's __init__)
    if dataset_meta is None or getattr(dataset_meta, "root", None) is None:
        raise DextacFeatureError(
            "dextac_act needs the dataset (dataset_meta with a root) to compute the statistics of its "
            "[Δq, F, CoP] targets: the dataset's own action stats describe absolute joint positions"
        )
    state, action, episodes = load_state_action_episodes(dataset_meta.root)
    mask = np.zeros(action.shape[1])
    if config.delta_q_actions:
        mask[JOINT_SLICE] = 1.0
    target = compute_chunk_action_stats(state, action, episodes, config.chunk_size, mask)
    if config.action_scale == "group":
        target = pool_group_scale(target, config.action_group_slices)
    target = {k: v.astype(np.float32) for k, v in target.items()}
    target[DEXTAC_ACTION_STATS_MARKER] = signature
    stats[ACTION] = target
    logger.info(
        "dextac_act: action target stats over %d chunk frames (relative joints=%s, scale=%s): std Δq "
        "%.4g rad, F %.4g N, CoP %.4g mm",
        int(target["count"][0]),
        config.delta_q_actions,
        config.action_scale,
        float(target["std"][config.action_group_slices["delta_q"]].mean()),
        float(target["std"][config.action_group_slices["force"]].mean()),
        float(target["std"][config.action_group_slices["cop"]].mean()),
    )
    return stats


@ProcessorStepRegistry.register("dextac_cop_target_mask")
@dataclass
class DextacCopTargetMaskStep(ProcessorStep):
    """Training: marks which target dims count (:func:`cop_target_mask`) while the action still holds the
    taught forces in newtons, before normalizing. The mask travels in the complementary data to the batch
    (``TARGET_MASK_KEY``), where the policy's L1 skips the CoP of frames without contact. Without an action
    (inference) it does nothing."""

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        action = transition.get(TransitionKey.ACTION)
        if not isinstance(action, torch.Tensor) or action.shape[-1] != len(ACTION_KEYS):
            return transition
        new_transition = transition.copy()
        comp = dict(new_transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        comp[TARGET_MASK_KEY] = cop_target_mask(action)
        new_transition[TransitionKey.COMPLEMENTARY_DATA] = comp
        return new_transition

    def transform_features(self, features):
        return features


@ProcessorStepRegistry.register("dextac_chunk_id")
@dataclass
class DextacChunkIdStep(ProcessorStep):
    """First postprocessor step: moves the chunk id a per-tick action carries (:mod:`.chunk_tag`)
    into the transition's complementary data, before unnormalizing makes a new tensor without it."""

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        action = transition.get(TransitionKey.ACTION)
        chunk_id = chunk_id_of(action) if isinstance(action, torch.Tensor) else None
        if chunk_id is None:
            return transition
        new_transition = transition.copy()
        comp = dict(new_transition.get(TransitionKey.COMPLEMENTARY_DATA) or {})
        comp[CHUNK_ID_KEY] = chunk_id
        new_transition[TransitionKey.COMPLEMENTARY_DATA] = comp
        return new_transition

    def transform_features(self, features):
        return features


@ProcessorStepRegistry.register("dextac_absolute_joint_actions")
@dataclass
class DextacAbsoluteJointActionsStep(AbsoluteActionsProcessorStep):
    """Δq -> absolute joint positions, anchored at the joint angles of the observation the chunk was
    predicted from.

    A whole chunk (B, chunk, 20), or a single action without a chunk id, is anchored at the observation
    just preprocessed. Single actions as ``select_action`` hands them out, one per tick, carry their
    chunk's id (put in the complementary data by :class:`DextacChunkIdStep`): the anchor is taken when
    a new id arrives and serves that chunk's actions only, so it cannot outlive its chunk or its
    episode. LeRobot's own step re-anchors every tick, which makes the targets drift through a chunk.
    """

    # Read by lerobot_compat/rollout.py: the anchor belongs to a chunk, so LeRobot's refusal of relative actions
    # under sync inference (its own step re-anchors every tick) does not apply. A class attribute, not saved.
    anchors_per_chunk = True
    # Stored only by postprocessors saved before chunk ids (they anchored by counting ticks, which leaks
    # across lerobot-eval episodes); such a checkpoint is refused with a message, never run.
    chunk_period: int | None = None
    _chunk_id: int | None = field(default=None, init=False, repr=False)
    _anchor: torch.Tensor | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if self.chunk_period is not None:
            raise ValueError(
                f"this dextac_act postprocessor was saved by an older lerobot_dextac (chunk_period="
                f"{self.chunk_period}): its per-tick anchor leaked from one lerobot-eval episode into the "
                "next. Rebuild its processors with make_dextac_act_pre_post_processors(config, "
                "dataset_meta=...) and save them over the checkpoint's, or retrain"
            )

    def __call__(self, transition: EnvTransition) -> EnvTransition:
        if not self.enabled:
            return transition
        if self.relative_step is None or self.relative_step.get_cached_state() is None:
            raise RuntimeError(
                "dextac_act postprocessor needs the joint angles of the observation: run the "
                "preprocessor on that observation first"
            )
        action = transition.get(TransitionKey.ACTION)
        if action is None:
            return transition
        anchor = self.relative_step.get_cached_state()
        chunk_id = (transition.get(TransitionKey.COMPLEMENTARY_DATA) or {}).get(CHUNK_ID_KEY)
        if chunk_id is not None and action.ndim == 2:
            if chunk_id != self._chunk_id:
                self._chunk_id, self._anchor = chunk_id, anchor
            anchor = self._anchor
        new_transition = transition.copy()
        mask = self.relative_step._build_mask(action.shape[-1])
        new_transition[TransitionKey.ACTION] = to_absolute_actions(action, anchor, mask)
        return new_transition

    def reset(self) -> None:
        self._chunk_id = None
        self._anchor = None

    def get_config(self) -> dict[str, Any]:
        return {"enabled": self.enabled}


def make_dextac_act_pre_post_processors(
    config: DextacActConfig,
    dataset_stats: dict[str, dict[str, torch.Tensor]] | None = None,
    dataset_meta: Any | None = None,
):
    """Pre/post processor pipelines of dextac_act (LeRobot naming convention for the factory).

    ``dataset_meta`` (LeRobotDatasetMetadata) is needed to compute the Δq target statistics; when not
    given, the metadata that ``make_policy`` attached to the config is used.
    """
    meta = dataset_meta if dataset_meta is not None else getattr(config, "_runtime_dataset_meta", None)
    stats = dextac_action_stats(config, dataset_stats, meta)
    steps = make_default_policy_processor_steps(config, stats, normalizer_device=config.device)
    relative = RelativeActionsProcessorStep(
        enabled=config.delta_q_actions,
        exclude_joints=list(config.relative_exclude_joints),
        action_names=list(config.action_feature_names or ACTION_KEYS),
    )
    absolute = DextacAbsoluteJointActionsStep(enabled=config.delta_q_actions, relative_step=relative)
    return make_policy_processor_pipelines(
        input_steps=[
            steps.rename_observations,
            steps.add_batch_dim,
            relative,
            DextacCopTargetMaskStep(),
            steps.to_device,
            steps.normalize,
        ],
        output_steps=[DextacChunkIdStep(), steps.unnormalize, absolute, steps.to_cpu],
    )
