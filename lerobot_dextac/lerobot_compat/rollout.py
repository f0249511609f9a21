"""Stock ``lerobot-rollout`` (LeRobot 0.6.1) driving ``gex_dextac`` and ``dextac_act``.

:func:`install_rollout_support` wraps ``lerobot.rollout.build_rollout_context`` (in ``lerobot.rollout``,
``lerobot.rollout.context`` and the ``lerobot-rollout`` script, where loaded). For a run whose robot is
``gex_dextac`` or whose policy is ``dextac_act`` the wrapper

1. refuses what LeRobot 0.6.1 cannot do with them (``--inference.type=rtc``, ``--strategy.type=dagger``) with a
   message naming ``lerobot-dextac-rollout``, before anything is loaded or connected;
2. passes LeRobot's default robot-side pipelines with one step, :class:`DextacRobotFeaturesStep`, whose
   ``transform_features`` gives back the robot's force and CoP features: ``build_rollout_context`` keeps only
   scalar features named ``*.pos`` / ``*.vel`` (plus cameras) before it asks the pipelines, so without it the
   20-vector ``observation.state`` would reach the policy as 11 joints and the F_d, C_d of the action would
   have no names (the dataset's ``action`` and ``observation.state`` are the robot's 20 names, as
   lerobot-record writes them);
3. lets LeRobot build the ``dextac_act`` processors from the checkpoint as always, then (while it runs,
   ``lerobot.rollout.context.make_pre_post_processors`` is wrapped) hands the sync engine the preprocessor
   with its ``RelativeActionsProcessorStep`` seen through :class:`ChunkAnchoredRelativeActions`: LeRobot refuses
   any enabled ``RelativeActionsProcessorStep`` under sync inference because its own absolute step re-anchors
   every tick (the targets drift through a chunk). Ours (``DextacAbsoluteJointActionsStep``) anchors once per
   chunk by the chunk id the policy tags its actions with, so the refusal does not apply; the view is only
   put in where that pairing is checked. Saved checkpoints are untouched (same registry names, same files);
4. after LeRobot built the context: the action keys in the robot's 20-name order (LeRobot derives them from
   the filtered ``*.pos`` keys) with a sync engine built for them (``create_inference_engine``), and the
   "initial position" the strategies return to completed with F_d = 0 and C_d = no-contact CoP (LeRobot keeps
   only ``*.pos`` keys, which ``gex_dextac.send_action`` refuses as incomplete).
"""

from __future__ import annotations

import dataclasses
import functools
import logging
import sys
from contextlib import contextmanager
from typing import Any

from lerobot.processor import ProcessorStep

logger = logging.getLogger(__name__)

ROBOT_TYPE = "gex_dextac"
POLICY_TYPE = "dextac_act"
OWN_TOOL = "lerobot-dextac-rollout"
# Modules that hold a name ``build_rollout_context`` the CLI or an API user calls.
_TARGET_MODULES = ("lerobot.rollout.context", "lerobot.rollout", "lerobot.scripts.lerobot_rollout")
_WRAPPED_MARK = "__dextac_rollout_wrapper__"


class DextacRolloutRefused(ValueError):
    """What stock lerobot-rollout cannot do with gex_dextac / dextac_act in LeRobot 0.6.1."""


def install_rollout_support() -> bool:
    """Wrap ``build_rollout_context`` wherever LeRobot's rollout is already imported (nothing is imported here:
    the plugin is imported by every LeRobot CLI and must stay cheap). Idempotent; True if the wrapper is in
    place in ``lerobot.rollout.context``."""
    context = sys.modules.get("lerobot.rollout.context")
    if context is None:
        return False
    original = getattr(context, "build_rollout_context", None)
    needed = ("make_pre_post_processors", "make_default_processors")
    if original is None or not all(hasattr(context, n) for n in needed):
        logger.warning("lerobot_dextac: lerobot.rollout.context is not LeRobot 0.6.1's layout; lerobot-rollout "
                       "cannot drive gex_dextac/dextac_act, use %s", OWN_TOOL)
        return False
    if getattr(original, _WRAPPED_MARK, False):
        original = original.__wrapped__

    @functools.wraps(original)
    def build_rollout_context(cfg, shutdown_event, *args, **kwargs):
        return build_dextac_rollout_context(original, cfg, shutdown_event, *args, **kwargs)

    setattr(build_rollout_context, _WRAPPED_MARK, True)
    for name in _TARGET_MODULES:
        module = sys.modules.get(name)
        current = getattr(module, "build_rollout_context", None)
        if current is not None and not getattr(current, _WRAPPED_MARK, False):
            module.build_rollout_context = build_rollout_context
    return True


def is_dextac_run(cfg) -> bool:
    return (getattr(getattr(cfg, "robot", None), "type", None) == ROBOT_TYPE
            or getattr(getattr(cfg, "policy", None), "type", None) == POLICY_TYPE)


def check_supported(cfg) -> None:
    """Raise :class:`DextacRolloutRefused` for what LeRobot 0.6.1's rollout cannot do with our robot/policy."""
    from lerobot.rollout.configs import DAggerStrategyConfig
    from lerobot.rollout.inference import RTCInferenceConfig

    what = f"--robot.type={cfg.robot.type} --policy.type={cfg.policy.type}"
    if isinstance(cfg.inference, RTCInferenceConfig):
        raise DextacRolloutRefused(
            f"lerobot-rollout --inference.type=rtc cannot run {what}: RTC guides the denoising of a flow-matching "
            "policy (predict_action_chunk(inference_delay=..., prev_chunk_left_over=...)); dextac_act (ACT) decodes "
            "a chunk in one forward pass and has nothing to guide, and LeRobot 0.6.1's RTC engine routes only the "
            "*.pos/*.vel robot features (the F_d/C_d channels would be lost). Use --inference.type=sync (the "
            f"default) or {OWN_TOOL}")
    if isinstance(cfg.strategy, DAggerStrategyConfig):
        raise DextacRolloutRefused(
            f"lerobot-rollout --strategy.type=dagger cannot run {what}: a gex_kinesthetic takeover needs the hand's "
            "motors backdrivable (--robot.mode=teaching) during a correction and driven (deployment) otherwise, and "
            "LeRobot 0.6.1's DAgger strategy tells the robot nothing when a correction starts or ends (it only "
            "reads the teleoperator and forwards its action to send_action). Record corrections with "
            f"lerobot-record --robot.mode=teaching --teleop.type=gex_kinesthetic, or deploy with {OWN_TOOL}")


def build_dextac_rollout_context(original, cfg, shutdown_event, teleop_action_processor=None,
                                 robot_action_processor=None, robot_observation_processor=None):
    """``build_rollout_context`` for a DexTac run (see the module doc); any other run goes to LeRobot's."""
    if not is_dextac_run(cfg):
        return original(cfg, shutdown_event, teleop_action_processor, robot_action_processor,
                        robot_observation_processor)
    check_supported(cfg)
    from lerobot.processor import make_default_processors
    from lerobot.robots import make_robot_from_config

    probe = make_robot_from_config(cfg.robot)  # not connected: only its feature names (the features need no connection)
    obs_features, action_features = dict(probe.observation_features), dict(probe.action_features)
    del probe
    default_t, default_r, default_o = make_default_processors()
    if teleop_action_processor is None:
        teleop_action_processor = dataclasses.replace(
            default_t, steps=[*default_t.steps, DextacRobotFeaturesStep(action=action_features)])
    if robot_observation_processor is None:
        robot_observation_processor = dataclasses.replace(
            default_o, steps=[*default_o.steps, DextacRobotFeaturesStep(observation=obs_features)])
    if robot_action_processor is None:
        robot_action_processor = default_r
    with _chunk_anchored_processors(), _without_action_order_warning():
        ctx = original(cfg, shutdown_event, teleop_action_processor, robot_action_processor,
                       robot_observation_processor)
    return _complete_context(ctx, action_features)


class _ActionOrderWarningFilter(logging.Filter):
    """Drops LeRobot's "policy.action_feature_names length (20) != dataset action dim (11)": it compares the
    policy's 20 names with the 11 ``.pos`` keys LeRobot keeps, and :func:`_complete_context` then restores the 20,
    so the warning would tell the user of a mismatch that does not reach the hand."""

    def filter(self, record: logging.LogRecord) -> bool:
        return not str(record.msg).startswith("policy.action_feature_names length")


@contextmanager
def _without_action_order_warning():
    context_logger = logging.getLogger("lerobot.rollout.context")
    quiet = _ActionOrderWarningFilter()
    context_logger.addFilter(quiet)
    try:
        yield
    finally:
        context_logger.removeFilter(quiet)


def _complete_context(ctx, action_features: dict):
    from lerobot.rollout.inference import SyncInferenceConfig, create_inference_engine
    from lerobot.utils.constants import ACTION

    names = list(ctx.data.dataset_features[ACTION]["names"])
    if names != list(action_features):
        raise RuntimeError(f"lerobot-rollout built the action {names}, the robot's is {list(action_features)}: "
                           f"use {OWN_TOOL}")
    cfg = ctx.runtime.cfg
    if list(ctx.data.ordered_action_keys) != names and isinstance(cfg.inference, SyncInferenceConfig):
        ctx.policy.inference = create_inference_engine(
            cfg.inference, policy=ctx.policy.policy, preprocessor=ctx.policy.preprocessor,
            postprocessor=ctx.policy.postprocessor, robot_wrapper=ctx.hardware.robot_wrapper,
            hw_features=ctx.data.hw_features, dataset_features=ctx.data.dataset_features,
            ordered_action_keys=names, task=cfg.dataset.single_task if cfg.dataset else cfg.task, fps=cfg.fps,
            device=cfg.device, use_torch_compile=cfg.use_torch_compile,
            compile_warmup_inferences=cfg.compile_warmup_inferences, shutdown_event=ctx.runtime.shutdown_event)
        ctx.data.ordered_action_keys = names
    initial = ctx.hardware.initial_position
    if initial is not None and ctx.hardware.robot_wrapper.name == ROBOT_TYPE:
        from lerobot_dextac.features import COP_KEYS, FORCE_KEYS
        from lerobot_dextac.tactile.biotip import NO_CONTACT_COP_MM

        no_contact = dict(zip(COP_KEYS, [float(v) for _ in FORCE_KEYS for v in NO_CONTACT_COP_MM], strict=True))
        ctx.hardware.initial_position = {k: initial.get(k, no_contact.get(k, 0.0)) for k in action_features}
    return ctx


@contextmanager
def _chunk_anchored_processors():
    """While LeRobot builds the context, its ``make_pre_post_processors`` hands back a ``dextac_act``
    preprocessor whose relative step is seen through :class:`ChunkAnchoredRelativeActions`."""
    import lerobot.rollout.context as context

    original = context.make_pre_post_processors

    @functools.wraps(original)
    def make_pre_post_processors(policy_cfg, *args, **kwargs):
        pre, post = original(policy_cfg, *args, **kwargs)
        if getattr(policy_cfg, "type", None) == POLICY_TYPE:
            pre = with_chunk_anchored_relative_step(pre, post)
        return pre, post

    context.make_pre_post_processors = make_pre_post_processors
    try:
        yield
    finally:
        context.make_pre_post_processors = original


def with_chunk_anchored_relative_step(preprocessor, postprocessor):
    """The preprocessor with each ``RelativeActionsProcessorStep`` that a postprocessor step declaring
    ``anchors_per_chunk`` (``DextacAbsoluteJointActionsStep``) takes its anchor from, seen through
    :class:`ChunkAnchoredRelativeActions` (same object inside, same results); other steps stay as they are
    (and LeRobot's refusal stands)."""
    from lerobot.processor import RelativeActionsProcessorStep

    paired = {id(s.relative_step) for s in postprocessor.steps  # DextacAbsoluteJointActionsStep says so
              if getattr(s, "anchors_per_chunk", False) and s.enabled and getattr(s, "relative_step", None) is not None}
    steps = [ChunkAnchoredRelativeActions(s) if isinstance(s, RelativeActionsProcessorStep) and id(s) in paired
             else s for s in preprocessor.steps]
    return dataclasses.replace(preprocessor, steps=steps)


class ChunkAnchoredRelativeActions(ProcessorStep):
    """LeRobot's ``RelativeActionsProcessorStep`` of a ``dextac_act`` preprocessor, delegated to unchanged, but
    not an instance of it: LeRobot 0.6.1 refuses that class under sync inference because its paired absolute
    step re-anchors every tick; dextac_act's absolute step anchors per chunk (its ``relative_step`` stays the
    inner step). Built only for lerobot-rollout; saved, it is the inner step again (its registry name and config)."""

    _registry_name = "relative_actions_processor"  # not registered: the name of the step it views

    def __init__(self, inner):
        self.inner = inner

    def __call__(self, transition):
        return self.inner(transition)

    def __getattr__(self, name: str) -> Any:  # enabled, get_cached_state, _build_mask, ...
        if name == "inner":
            raise AttributeError(name)
        return getattr(self.inner, name)

    def get_config(self) -> dict[str, Any]:
        return self.inner.get_config()

    def state_dict(self):
        return self.inner.state_dict()

    def load_state_dict(self, state) -> None:
        self.inner.load_state_dict(state)

    def reset(self) -> None:
        self.inner.reset()

    def transform_features(self, features):
        return self.inner.transform_features(features)


@dataclasses.dataclass
class DextacRobotFeaturesStep(ProcessorStep):
    """Robot-side pipeline step of lerobot-rollout: data unchanged; ``transform_features`` gives the robot's own
    action / observation features (in the robot's order) where LeRobot's rollout kept only ``*.pos``/``*.vel``
    scalars and cameras."""

    action: dict | None = None
    observation: dict | None = None

    def __call__(self, transition):
        return transition

    def transform_features(self, features):
        from lerobot.configs import PipelineFeatureType

        out = dict(features)
        if self.action is not None:
            out[PipelineFeatureType.ACTION] = dict(self.action)
        if self.observation is not None:
            out[PipelineFeatureType.OBSERVATION] = dict(self.observation)
        return out
