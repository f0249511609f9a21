"""``dextac_replay`` policy: replays a taught (T, 20) DexTac action sequence open-loop, one action per
``select_action`` call, holding the last one after the end. Observations are only checked (shape), not
used: perturbations are what the env's tactile controller has to absorb."""

from __future__ import annotations

import torch
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import OBS_STATE
from torch import Tensor

from lerobot_dextac.features import STATE_KEYS

from .configuration_dextac_replay import ACTION_SHAPE, DextacReplayConfig


class DextacReplayPolicy(PreTrainedPolicy):
    config_class = DextacReplayConfig
    name = "dextac_replay"

    def __init__(self, config: DextacReplayConfig, **kwargs):
        super().__init__(config)
        config.validate_features()
        self.config = config
        # A buffer, not a parameter: saved in model.safetensors, never trained.
        self.register_buffer("taught_actions", torch.zeros(config.n_actions, *ACTION_SHAPE))
        self._t = 0

    def set_actions(self, actions) -> None:
        a = torch.as_tensor(actions, dtype=torch.float32)
        if a.ndim != 2 or tuple(a.shape[1:]) != ACTION_SHAPE or a.shape[0] != self.config.n_actions:
            raise ValueError(f"taught actions must be ({self.config.n_actions}, {ACTION_SHAPE[0]}) in ACTION_KEYS "
                             f"order, got {tuple(a.shape)}")
        if not torch.isfinite(a).all():
            raise ValueError("taught actions contain NaN/inf")
        self.taught_actions.copy_(a)

    def reset(self) -> None:
        self._t = 0

    def get_optim_params(self) -> dict:
        return {}

    def forward(self, batch: dict[str, Tensor]):
        raise NotImplementedError("dextac_replay is scripted: there is nothing to train")

    def _batch_size(self, batch: dict[str, Tensor]) -> int:
        state = batch.get(OBS_STATE)
        if state is None:
            raise ValueError(f"dextac_replay expects {OBS_STATE!r} in the batch; got keys {sorted(batch)}")
        if state.shape[-1] != len(STATE_KEYS):
            raise ValueError(f"{OBS_STATE} must have {len(STATE_KEYS)} values in STATE_KEYS order, got shape "
                             f"{tuple(state.shape)}: the env's features do not match the DexTac contract")
        return state.shape[0] if state.ndim > 1 else 1

    def predict_action_chunk(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """The rest of the taught sequence from the current index, (B, T - t, 20)."""
        b = self._batch_size(batch)
        rest = self.taught_actions[min(self._t, self.config.n_actions - 1):]
        return rest.unsqueeze(0).expand(b, -1, -1).clone()

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor], **kwargs) -> Tensor:
        """Action t of the taught sequence for every env of the batch, (B, 20) in ACTION_KEYS order."""
        b = self._batch_size(batch)
        a = self.taught_actions[min(self._t, self.config.n_actions - 1)]
        self._t += 1
        return a.unsqueeze(0).expand(b, -1).clone()


__all__ = ["DextacReplayPolicy"]
