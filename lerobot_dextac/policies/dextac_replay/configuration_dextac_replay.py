"""Config of the ``dextac_replay`` scripted policy. Imported at plugin registration: keep it cheap
(no torch model building)."""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.configs import FeatureType, NormalizationMode, PolicyFeature, PreTrainedConfig
from lerobot.optim import AdamConfig
from lerobot.utils.constants import ACTION, OBS_STATE

from lerobot_dextac.features import ACTION_KEYS, STATE_KEYS

ACTION_SHAPE = (len(ACTION_KEYS),)


@PreTrainedConfig.register_subclass("dextac_replay")
@dataclass
class DextacReplayConfig(PreTrainedConfig):
    """Open-loop replay of ``n_actions`` taught actions (T, 20), stored as a buffer in model.safetensors."""

    n_actions: int = 1  # T: length of the taught sequence (fixes the buffer's shape at load time)
    # Provenance of the taught sequence (lerobot-dextac-replay-policy fills these in).
    demo_syringe_ml: int | None = None
    demo_seed: int | None = None
    demo_start: str | None = None
    demo_outcome: str | None = None
    # Nothing is normalised: the stored actions are already in env units (rad, N, mm).
    normalization_mapping: dict[str, NormalizationMode] = field(
        default_factory=lambda: {
            "VISUAL": NormalizationMode.IDENTITY,
            "STATE": NormalizationMode.IDENTITY,
            "ACTION": NormalizationMode.IDENTITY,
        }
    )
    input_features: dict[str, PolicyFeature] | None = field(
        default_factory=lambda: {OBS_STATE: PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_KEYS),))}
    )
    output_features: dict[str, PolicyFeature] | None = field(
        default_factory=lambda: {ACTION: PolicyFeature(type=FeatureType.ACTION, shape=ACTION_SHAPE)}
    )
    push_to_hub: bool = False  # scripted checkpoints are local artefacts

    def __post_init__(self) -> None:
        super().__post_init__()
        if self.n_actions < 1:
            raise ValueError(f"n_actions must be >= 1, got {self.n_actions!r}")

    @property
    def observation_delta_indices(self) -> None:
        return None

    @property
    def action_delta_indices(self) -> None:
        return None

    @property
    def reward_delta_indices(self) -> None:
        return None

    def get_optimizer_preset(self) -> AdamConfig:
        return AdamConfig(lr=0.0)  # nothing to train; LeRobot's API asks for a preset anyway

    def get_scheduler_preset(self) -> None:
        return None

    def validate_features(self) -> None:
        """The replayed actions are DexTac 20-vectors: the (env-derived) action feature must be (20,)."""
        ft = (self.output_features or {}).get(ACTION)
        if ft is None or tuple(ft.shape) != ACTION_SHAPE:
            raise ValueError(
                f"dextac_replay outputs actions of shape {ACTION_SHAPE} in ACTION_KEYS order {list(ACTION_KEYS)}; "
                f"the env/dataset action feature is {None if ft is None else tuple(ft.shape)}"
            )
