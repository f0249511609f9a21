"""Config of ``dextac_act``: the DexTac contact-aware ACT policy (paper Sec. III-C, eq. 5).

State: the fixed RGB image, the six BioTip tactile images and the joint angles q_t. Action chunk:
joint variations Δq (relative to q_t at prediction time), fingertip forces F_d (N) and CoPs C_d (mm).
The dataset keeps absolute taught joint positions; the conversion lives in the policy processors.

This module is imported by ``import lerobot_dextac`` (plugin registration), so it must stay cheap:
no torch model building, no torchvision import.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.policies.act.configuration_act import ACTConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    COP_KEYS,
    COP_SLICE,
    DEFAULT_IMAGE_HW,
    FIXED_CAMERA,
    FORCE_KEYS,
    FORCE_SLICE,
    JOINT_KEYS,
    JOINT_SLICE,
    N_JOINTS,
    STATE_KEYS,
    TACTILE_CAMERAS,
)

logger = logging.getLogger(__name__)

# "auto": bfloat16 where the CPU multiplies bf16 in hardware, float32 elsewhere (cpu_dtype.py).
INFERENCE_DTYPES = ("auto", "bfloat16", "float32")

ACTION_GROUPS: tuple[str, ...] = ("delta_q", "force", "cop")
ACTION_SCALE_MODES: tuple[str, ...] = ("group", "per_dim")
CAMERA_EMBEDDING_MODES: tuple[str, ...] = ("factorized", "per_camera", "none")


def _require_vector(features: dict, key: str, role: str, verb: str, names, note: str = "") -> None:
    """``key`` must be among ``features`` as a vector of len(names) (else DextacFeatureError naming it)."""
    if key not in features:
        raise DextacFeatureError(f"no '{key}' {role} feature; dextac_act {verb} {list(names)}")
    shape = tuple(features[key].shape)
    if shape != (len(names),):
        raise DextacFeatureError(f"'{key}' has shape {shape}; dextac_act needs ({len(names)},) = {list(names)}{note}")


class DextacFeatureError(ValueError):
    """The dataset cannot feed the inputs/outputs this config asks for."""


def image_key(camera: str) -> str:
    return f"{OBS_IMAGES}.{camera}"


@PreTrainedConfig.register_subclass("dextac_act")
@dataclass
class DextacActConfig(ACTConfig):
    """ACT config plus the DexTac input selection, action representation and CPU speed switches.

    Ablations (one yaml each in ``configs/policy/``):
      - full DexTac: defaults;
      - ``use_cop_correction=False`` ("w/o CoP"): same network and inputs, deployed with the controller's
        ``force`` mode (its default in deployment; ``--env.controller.mode`` / ``--robot.controller.mode`` override);
      - ``use_tactile=False`` ("w/o Tactile"): RGB and joints only, no force/CoP correction downstream;
      - ``use_rgb=False`` (purely tactile experiment): tactile images and joints only.

    Args (beyond ACTConfig):
        image_hw: (height, width) in pixels every selected camera must have in the dataset.
        use_rgb: read ``observation.images.fixed_rgb``.
        use_tactile: read the six tactile images ``<finger>_tactile_<left|right>``.
        state_includes_force_cop: also feed the measured forces/CoPs of ``observation.state`` to the
            network (the paper feeds joint angles only; needs ``use_tactile``).
        use_force_correction / use_cop_correction: the controller mode the checkpoint deploys with unless
            told otherwise (:func:`deployment_controller_mode`): lerobot-eval, lerobot-record, lerobot-rollout
            and lerobot-dextac-rollout with ``--policy.path`` and no ``--env.controller.mode`` /
            ``--robot.controller.mode`` run position (no force correction), force (no CoP correction) or
            force_cop. They do not change training.
        delta_q_actions: train on Δq = q_action - q_t for the joint part (the paper's action).
        action_scale: "group" pools the normalization scale of each action group (Δq, F, CoP) over
            its dims, so a finger that rarely touches does not get a near-zero std; "per_dim" is
            LeRobot's per-dimension mean/std.
        loss_weight_delta_q / loss_weight_force / loss_weight_cop: per-group weight of the L1 term.
        camera_embedding: learned embedding added to each camera's tokens: "factorized" (modality +
            finger + stereo side), "per_camera" (one vector per camera), "none" (stock ACT).
        cpu_bf16_autocast: bf16 autocast of backbone and transformer in training on CPU; None (default):
            on where the CPU has bf16 matrix units (AMX, AVX512-BF16), off elsewhere (see cpu_dtype).
        channels_last: channels-last memory format for the backbone.
        fast_inference: at eval, run a frozen copy of the network with conv+BN folded, channels-last
            and ``inference_dtype`` weights; rebuilt whenever the weights may have changed.
        inference_dtype: "bfloat16", "float32" or "auto" (default: bfloat16 where the CPU has bf16
            matrix units, float32 elsewhere) for that copy.
        compile_inference: on CPU, ``torch.compile`` that copy (inductor, weights frozen as
            constants: fused and prepacked oneDNN kernels, about half the eager time). The first
            prediction per process and input shape compiles (30-45 s here; it needs a C++ compiler);
            if compiling fails the eager copy runs, with one warning.
    """

    # The paper's ACT sizes: ResNet-18, 512-channel map projected to 256.
    dim_model: int = 256
    chunk_size: int = 100
    n_action_steps: int = 100
    # The paper's ImageNet ResNet-18: from the local torch cache, else downloaded there by torchvision as
    # stock ACT does, unless HF_HUB_OFFLINE is set or download_backbone_weights is false (then random init).
    pretrained_backbone_weights: str | None = "ResNet18_Weights.IMAGENET1K_V1"
    download_backbone_weights: bool = True

    # Paper: Adam, lr 1e-4 (backbone included).
    optimizer_lr: float = 1e-4
    optimizer_lr_backbone: float = 1e-4
    optimizer_weight_decay: float = 0.0

    image_hw: tuple[int, int] = DEFAULT_IMAGE_HW
    use_rgb: bool = True
    use_tactile: bool = True
    state_includes_force_cop: bool = False
    use_force_correction: bool = True
    use_cop_correction: bool = True

    # Not named LeRobot's ``use_relative_actions``: lerobot-train would then override processor steps
    # by LeRobot's step names when fine-tuning from --policy.path, and this policy uses its own
    # absolute step (chunk-anchored, see the processor module).
    delta_q_actions: bool = True
    # Names of the action dims that stay absolute (LeRobot's RelativeActionsProcessorStep convention).
    relative_exclude_joints: list[str] = field(default_factory=lambda: list(FORCE_KEYS + COP_KEYS))
    action_feature_names: list[str] | None = None
    action_scale: str = "group"
    loss_weight_delta_q: float = 1.0
    loss_weight_force: float = 1.0
    loss_weight_cop: float = 1.0

    camera_embedding: str = "factorized"

    cpu_bf16_autocast: bool | None = None  # None: per CPU (bf16 is 12x slower where it is emulated)
    channels_last: bool = True
    fast_inference: bool = True
    inference_dtype: str = "auto"  # "auto": per CPU, as cpu_bf16_autocast
    compile_inference: bool = True
    # Column-first action-chunk queries in LeRobot's dataset reader (lerobot_compat.install_fast_chunk_queries):
    # LeRobot's query formats the whole rows of a 100-frame chunk, marker clouds (and PNG images) included:
    # 5x slower training on a DexTac video dataset, 37 s per batch with PNG. false: LeRobot's reader.
    fast_chunk_queries: bool = True

    def __post_init__(self):
        super().__post_init__()
        from lerobot_dextac.lerobot_compat.rollout import install_rollout_support

        install_rollout_support()  # stock lerobot-rollout, if loaded after the plugin (idempotent, 10 ms)
        if not (self.use_rgb or self.use_tactile):
            raise ValueError("dextac_act needs at least one camera: use_rgb and use_tactile are both False.")
        if self.state_includes_force_cop and not self.use_tactile:
            raise ValueError(
                "state_includes_force_cop=True needs use_tactile=True: the 'w/o Tactile' policy must not "
                "read force/CoP."
            )
        if self.action_scale not in ACTION_SCALE_MODES:
            raise ValueError(f"action_scale={self.action_scale!r}; allowed: {ACTION_SCALE_MODES}")
        if self.camera_embedding not in CAMERA_EMBEDDING_MODES:
            raise ValueError(f"camera_embedding={self.camera_embedding!r}; allowed: {CAMERA_EMBEDDING_MODES}")
        if self.inference_dtype not in INFERENCE_DTYPES:
            raise ValueError(f"inference_dtype={self.inference_dtype!r}; allowed: {list(INFERENCE_DTYPES)}")
        for name in ("loss_weight_delta_q", "loss_weight_force", "loss_weight_cop"):
            if getattr(self, name) < 0:
                raise ValueError(f"{name}={getattr(self, name)} must be >= 0")
        if self.loss_weight_delta_q + self.loss_weight_force + self.loss_weight_cop <= 0:
            raise ValueError("the three loss weights are all 0: nothing to train")
        action_mode = self.normalization_mapping.get("ACTION")
        if action_mode not in (NormalizationMode.MEAN_STD, "MEAN_STD"):
            raise ValueError(
                f"dextac_act normalizes the action groups itself through MEAN_STD stats; got ACTION "
                f"normalization {action_mode!r}, allowed: MEAN_STD"
            )
        if len(self.image_hw) != 2 or min(self.image_hw) <= 0:
            raise ValueError(f"image_hw={self.image_hw!r} must be (height, width) in pixels")
        self.image_hw = (int(self.image_hw[0]), int(self.image_hw[1]))

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=self.optimizer_lr, weight_decay=self.optimizer_weight_decay)

    # ---- inputs ---------------------------------------------------------------------------
    @property
    def cameras(self) -> tuple[str, ...]:
        """Camera names the policy reads, in token order."""
        return ((FIXED_CAMERA,) if self.use_rgb else ()) + (TACTILE_CAMERAS if self.use_tactile else ())

    @property
    def state_indices(self) -> list[int]:
        """Indices of ``observation.state`` (STATE_KEYS order) fed to the network."""
        return list(range(len(STATE_KEYS))) if self.state_includes_force_cop else list(range(N_JOINTS))

    def set_dataset_feature_metadata(self, features: dict) -> None:
        """Called by LeRobot's make_policy with the dataset's raw features, before the policy is built:
        check the names of the state and action vectors against the DexTac feature contract."""
        for key, expected in ((OBS_STATE, STATE_KEYS), (ACTION, ACTION_KEYS)):
            if key not in features:
                raise DextacFeatureError(f"dataset has no '{key}' feature; dextac_act needs {list(expected)}")
            names = features[key].get("names")
            if isinstance(names, dict):  # some datasets store {"axes": [...]}
                names = next(iter(names.values()), None)
            if names is None:
                continue  # shapes are checked in validate_features
            names = list(names)
            missing = [n for n in expected if n not in names]
            if missing:
                raise DextacFeatureError(
                    f"dataset feature '{key}' lacks {missing} (it has {names}); dextac_act needs "
                    f"{list(expected)} in that order (joints rad, forces N, CoPs mm)"
                )
            if names != list(expected):
                raise DextacFeatureError(
                    f"dataset feature '{key}' has names {names}; dextac_act needs exactly {list(expected)}"
                )
        self.action_feature_names = list(ACTION_KEYS)

    def validate_features(self) -> None:
        """Check that the dataset can feed every input this config asks for, then keep only those.

        Raises DextacFeatureError naming the missing or mismatched feature: a policy must never
        train silently on zeros for an input the dataset does not have.
        """
        inputs = dict(self.input_features or {})
        outputs = dict(self.output_features or {})
        _require_vector(outputs, ACTION, "output", "predicts", ACTION_KEYS, " (joint positions, F_d, C_d)")
        _require_vector(inputs, OBS_STATE, "input", "needs", STATE_KEYS)
        wanted = [image_key(c) for c in self.cameras]
        missing = [k for k in wanted if k not in inputs]
        if missing:
            raise DextacFeatureError(
                f"dataset lacks the image features {missing} that this config reads "
                f"(use_rgb={self.use_rgb}, use_tactile={self.use_tactile}); available images: "
                f"{sorted(k for k, f in inputs.items() if f.type is FeatureType.VISUAL)}"
            )
        expected_shape = (3, *self.image_hw)
        mismatched = {k: tuple(inputs[k].shape) for k in wanted if tuple(inputs[k].shape) != expected_shape}
        if mismatched:
            raise DextacFeatureError(
                f"image features {mismatched} (C, H, W) differ from the config's image_hw={self.image_hw} "
                f"(expected {expected_shape}); set --policy.image_hw or record at that size"
            )
        # Keep only what the network reads, so the no-tactile policy has no tactile inputs at all.
        self.input_features = {OBS_STATE: inputs[OBS_STATE], **{k: inputs[k] for k in wanted}}

    @property
    def action_group_slices(self) -> dict[str, slice]:
        """Slices of the 20-vector per action group (ACTION_KEYS order)."""
        return {"delta_q": JOINT_SLICE, "force": FORCE_SLICE, "cop": COP_SLICE}

    @property
    def action_loss_weights(self) -> list[float]:
        """Per-dim L1 weight, ACTION_KEYS order."""
        return (
            [self.loss_weight_delta_q] * len(JOINT_KEYS)
            + [self.loss_weight_force] * len(FORCE_KEYS)
            + [self.loss_weight_cop] * len(COP_KEYS)
        )


def contract_features(image_hw: tuple[int, int] = DEFAULT_IMAGE_HW) -> tuple[dict, dict]:
    """Policy features of a full DexTac dataset (all cameras), for building a policy without one."""
    inputs = {OBS_STATE: PolicyFeature(FeatureType.STATE, (len(STATE_KEYS),))}
    inputs.update({image_key(c): PolicyFeature(FeatureType.VISUAL, (3, *image_hw)) for c in CAMERAS})
    outputs = {ACTION: PolicyFeature(FeatureType.ACTION, (len(ACTION_KEYS),))}
    return inputs, outputs


# Register the policy's processor step with LeRobot's ProcessorStepRegistry whenever the policy type
# is registered: a saved pipeline names it and may be loaded before the policy class is (cheap: no
# model is built).
from . import processor_dextac_act  # noqa: E402,F401


def deployment_controller_mode(policy_config: dict) -> str | None:
    """The controller mode a checkpoint deploys with by default, from its saved ``config.json`` (a dict, so that
    no network code loads): a ``dextac_act`` without force correction runs "position", without CoP correction
    "force", else "force_cop"; None for other policy types (they name no mode)."""
    if policy_config.get("type") != "dextac_act":
        return None
    if not policy_config.get("use_force_correction", True):
        return "position"
    return "force_cop" if policy_config.get("use_cop_correction", True) else "force"


def controller_for_deployment(controller, flag: str):
    """``controller`` (a :class:`TactileControllerConfig`) with its mode chosen where it is ``from_policy`` (the
    default): the mode of this command line's ``--policy.path`` checkpoint (:func:`deployment_controller_mode`),
    else DexTac's force_cop. ``flag`` names the override in the log line."""
    from lerobot_dextac.controller.config_tactile_controller import FROM_POLICY, resolved
    from lerobot_dextac.lerobot_compat.policies import policy_config_from_cli

    if controller.mode != FROM_POLICY:
        return controller
    found = policy_config_from_cli()
    if found is None:  # no checkpoint: teaching, replays, a gym env of one's own
        return resolved(controller)
    path, policy_config = found
    mode = deployment_controller_mode(policy_config) if policy_config is not None else None
    why = f"the mode {path} was trained for" if mode is not None else f"{path} names none, DexTac's default"
    out = resolved(controller, mode)
    logger.info("tactile controller mode %s (%s); %s=position|force|force_cop overrides it", out.mode, why, flag)
    return out
