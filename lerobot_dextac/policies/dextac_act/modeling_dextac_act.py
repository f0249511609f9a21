"""``dextac_act`` policy: LeRobot's ACT with the DexTac inputs and a CPU-fast forward.

What differs from stock ACT (``lerobot.policies.act``), whose modules are reused by import:
- all cameras go through the shared ResNet-18 in one batched call (stock loops per camera);
- a learned camera embedding tells the transformer which image a token comes from (modality,
  finger, stereo side); stock ACT cannot tell the tactile images apart;
- the state token reads only the joint angles (paper) unless ``state_includes_force_cop``;
- the L1 term has per-group weights (Δq, F, CoP) and logs per-group losses;
- training on CPU runs under bf16 autocast where the CPU has bf16 units (AMX); inference runs a frozen
  copy with conv+BN folded, channels-last and (on such CPUs) bf16 weights, torch.compile'd on CPU.
The swapped layer classes behind the speed live in ``fast_layers``, the CPU dtype rules in ``cpu_dtype``.
"""

from __future__ import annotations

import copy
import itertools
import logging
import os
from contextlib import nullcontext
from pathlib import Path
from urllib.parse import urlparse

import einops
import torch
from lerobot.policies.act.modeling_act import ACT, ACTPolicy, ACTTemporalEnsembler
from lerobot.policies.pretrained import PreTrainedPolicy
from lerobot.utils.constants import ACTION, OBS_STATE
from torch import Tensor, nn

from lerobot_dextac.features import FINGERS, FIXED_CAMERA, STEREO_SIDES

from .chunk_tag import new_chunk_id, tag_chunk
from .configuration_dextac_act import ACTION_GROUPS, DextacActConfig, image_key
from .cpu_dtype import cpu_inference_dtype, use_cpu_bf16_autocast
from .fast_layers import (
    absorb_frozen_batchnorm,
    drop_attention_weights,
    fold_frozen_batchnorm,
    use_cheap_mask_dropout,
    use_dtype_keeping_batchnorm,
)
from .processor_dextac_act import TARGET_MASK_KEY, dextac_action_stats

logger = logging.getLogger(__name__)

OBS_IMAGE_STACK = "observation.images.dextac_stack"  # (B, N_cam, 3, H, W), built by the policy


def cached_backbone_weights_path(weights_name: str) -> Path:
    """Where torchvision would have cached ``weights_name`` (e.g. 'ResNet18_Weights.IMAGENET1K_V1')."""
    import torchvision

    weights = torchvision.models.get_weight(weights_name)
    return Path(torch.hub.get_dir()) / "checkpoints" / os.path.basename(urlparse(weights.url).path)


# The one command that puts the paper's backbone into the torch cache (torchvision downloads it there).
BACKBONE_CACHE_COMMAND = "python -c \"import torchvision; torchvision.models.resnet18(weights='IMAGENET1K_V1')\""


def hub_offline() -> bool:
    """Whether the user asked for no downloads: HF_HUB_OFFLINE, as LeRobot and huggingface_hub read it."""
    return os.environ.get("HF_HUB_OFFLINE", "").strip().upper() in ("1", "ON", "YES", "TRUE")


def load_backbone_weights(backbone: nn.Module, weights_name: str | None, download: bool = True) -> bool:
    """Load ImageNet weights into ``backbone``: from the local torch cache, else (with ``download`` and not
    offline) through torchvision's own download into that cache, as stock ACT does. Offline, or if the
    download fails, the backbone keeps its random init and one warning says how to cache the weights.
    Logs one line either way. Returns whether weights were loaded."""
    if weights_name is None:
        logger.info("dextac_act: backbone starts from random init (pretrained_backbone_weights=None)")
        return False
    path = cached_backbone_weights_path(weights_name)
    if path.is_file():
        state = torch.load(path, map_location="cpu", weights_only=True)
        source = f"cached {weights_name} ({path})"
    elif download and not hub_offline():
        import torchvision

        try:
            state = torchvision.models.get_weight(weights_name).get_state_dict(progress=False, check_hash=True)
        except Exception as err:  # noqa: BLE001 - no network, a proxy, a truncated file: train from scratch
            logger.warning("dextac_act: downloading %s failed (%s: %s): backbone starts from random init; "
                           "to cache it: %s", weights_name, type(err).__name__, err, BACKBONE_CACHE_COMMAND)
            return False
        source = f"{weights_name}, downloaded to {path}"
    else:
        why = "HF_HUB_OFFLINE is set" if download else "download_backbone_weights=false"
        logger.warning("dextac_act: %s not in the local torch cache (%s) and %s: backbone starts from random "
                       "init; to cache it: %s", weights_name, path, why, BACKBONE_CACHE_COMMAND)
        return False
    missing, _unexpected = backbone.load_state_dict(state, strict=False)  # fc.* is unexpected: dropped
    if missing:
        raise RuntimeError(f"backbone weights {source} lack {missing}")
    logger.info("dextac_act: backbone initialized from %s", source)
    return True


def camera_identity(camera: str) -> tuple[int, int, int]:
    """(modality, finger, side) indices of a camera name: modality 0 RGB / 1 tactile; finger 0 none,
    1.. FINGERS order; side 0 none, 1.. STEREO_SIDES order."""
    if camera == FIXED_CAMERA:
        return 0, 0, 0
    for fi, finger in enumerate(FINGERS):
        for si, side in enumerate(STEREO_SIDES):
            if camera == f"{finger}_tactile_{side}":
                return 1, fi + 1, si + 1
    raise ValueError(f"unknown DexTac camera {camera!r}")


class DextacCameraEmbedding(nn.Module):
    """One learned vector per camera (D,), added to all of that camera's image tokens."""

    def __init__(self, cameras: tuple[str, ...], dim: int, mode: str):
        super().__init__()
        self.mode = mode
        ids = torch.tensor([camera_identity(c) for c in cameras], dtype=torch.long)
        self.register_buffer("ids", ids, persistent=False)
        if mode == "factorized":
            # Shared parts let the two stereo images of a finger, or the three fingers' tactile
            # images, share what they have in common.
            self.modality = nn.Embedding(2, dim)
            self.finger = nn.Embedding(len(FINGERS) + 1, dim)
            self.side = nn.Embedding(len(STEREO_SIDES) + 1, dim)
        elif mode == "per_camera":
            self.camera = nn.Embedding(len(cameras), dim)
        for emb in self.children():
            nn.init.normal_(emb.weight, std=0.1)

    def forward(self) -> Tensor | None:
        """(N_cam, D) embeddings, or None for mode 'none'."""
        if self.mode == "factorized":
            return self.modality(self.ids[:, 0]) + self.finger(self.ids[:, 1]) + self.side(self.ids[:, 2])
        if self.mode == "per_camera":
            return self.camera.weight
        return None


class DextacAct(ACT):
    """ACT network with batched cameras, camera embeddings and a joint-angle state token."""

    def __init__(self, config: DextacActConfig):
        # Build ACT without torchvision's weights; load_backbone_weights loads (or fetches) them below.
        weights_name = config.pretrained_backbone_weights
        config.pretrained_backbone_weights = None
        try:
            super().__init__(config)
        finally:
            config.pretrained_backbone_weights = weights_name
        self.backbone_pretrained = load_backbone_weights(self.backbone, weights_name,
                                                         download=config.download_backbone_weights)
        use_dtype_keeping_batchnorm(self.backbone)
        absorb_frozen_batchnorm(self.backbone)
        drop_attention_weights(self)
        use_cheap_mask_dropout(self)

        dim = config.dim_model
        self.register_buffer("state_index", torch.tensor(config.state_indices), persistent=False)
        n_state = len(config.state_indices)
        if config.use_vae:
            self.vae_encoder_robot_state_input_proj = nn.Linear(n_state, dim)
        self.encoder_robot_state_input_proj = nn.Linear(n_state, dim)
        self.cameras = config.cameras
        self.camera_embed = DextacCameraEmbedding(self.cameras, dim, config.camera_embedding)
        # Only the input goes channels-last here (convs then run channels-last): channels-last weights
        # would give Adam non-contiguous state that the checkpoint writer (safetensors) refuses.
        self._img_pos_cache: dict[tuple, Tensor] = {}

    def _image_pos_embed(self, fmap: Tensor) -> Tensor:
        """(h*w, D) 2-D sinusoidal embedding of one feature map, cached per size/dtype/device."""
        # A compiled graph folds the embedding into a constant and never reads the cache: a lookup
        # there would make torch guard on the dict, and an eager call that fills it recompile the graph.
        compiling = torch.compiler.is_compiling()
        key = (fmap.shape[-2], fmap.shape[-1], fmap.dtype, fmap.device)
        if not compiling and key in self._img_pos_cache:
            return self._img_pos_cache[key]
        pos = self.encoder_cam_feat_pos_embed(fmap[:1].float()).to(fmap.dtype)  # (1, D, h, w)
        pos = einops.rearrange(pos, "1 d h w -> (h w) d")
        if not compiling:
            self._img_pos_cache[key] = pos
        return pos

    def _latent(self, state: Tensor, batch: dict[str, Tensor]) -> tuple[Tensor, Tensor | None, Tensor | None]:
        batch_size = state.shape[0]
        if not (self.config.use_vae and self.training and ACTION in batch):
            zeros = torch.zeros(batch_size, self.config.latent_dim, dtype=state.dtype, device=state.device)
            return zeros, None, None
        # VAE encoder over [cls, state, a_t..a_t+k] (as ACT): q_phi(z | s_t, a_t:t+k) of eq. 5.
        cls_embed = self.vae_encoder_cls_embed.weight.expand(batch_size, 1, -1)
        state_embed = self.vae_encoder_robot_state_input_proj(state).unsqueeze(1)
        action_embed = self.vae_encoder_action_input_proj(batch[ACTION])
        tokens = torch.cat([cls_embed.to(action_embed.dtype), state_embed, action_embed], dim=1)
        not_pad = torch.zeros(batch_size, 2, dtype=torch.bool, device=state.device)
        key_padding_mask = torch.cat([not_pad, batch["action_is_pad"]], dim=1)
        cls_out = self.vae_encoder(
            tokens.transpose(0, 1),
            pos_embed=self.vae_encoder_pos_enc.transpose(0, 1),
            key_padding_mask=key_padding_mask,
        )[0]
        params = self.vae_encoder_latent_output_proj(cls_out).float()
        mu = params[:, : self.config.latent_dim]
        log_sigma_x2 = params[:, self.config.latent_dim :]
        latent = mu + log_sigma_x2.div(2).exp() * torch.randn_like(mu)
        return latent, mu, log_sigma_x2

    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, tuple[Tensor | None, Tensor | None]]:
        """batch: OBS_STATE (B, 20) normalized, OBS_IMAGE_STACK (B, N_cam, 3, H, W) normalized, and in
        training ACTION (B, chunk, 20) + action_is_pad (B, chunk). Returns the (B, chunk, 20) float32
        normalized action chunk and the latent's (mu, 2 log sigma)."""
        cfg = self.config
        use_autocast = (self.training and batch[OBS_STATE].device.type == "cpu"
                        and use_cpu_bf16_autocast(cfg.cpu_bf16_autocast))
        ctx = torch.autocast("cpu", dtype=torch.bfloat16) if use_autocast else nullcontext()
        with ctx:
            return self._forward(batch)

    def _forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, tuple[Tensor | None, Tensor | None]]:
        cfg = self.config
        state = batch[OBS_STATE].index_select(-1, self.state_index)
        images = batch[OBS_IMAGE_STACK]
        batch_size, n_cam = images.shape[:2]
        dtype = self.encoder_latent_input_proj.weight.dtype
        latent, mu, log_sigma_x2 = self._latent(state, batch)

        tokens_1d = torch.stack(
            [self.encoder_latent_input_proj(latent.to(dtype)), self.encoder_robot_state_input_proj(state)]
        )  # (2, B, D)
        pos_1d = self.encoder_1d_feature_pos_embed.weight.unsqueeze(1)  # (2, 1, D)

        # All cameras in one backbone call: one big conv batch is much faster on CPU than N small ones.
        flat = images.flatten(0, 1)
        if cfg.channels_last:
            flat = flat.contiguous(memory_format=torch.channels_last)
        fmap = self.encoder_img_feat_input_proj(self.backbone(flat)["feature_map"])  # (B*N, D, h, w)
        pos_img = self._image_pos_embed(fmap)  # (h*w, D)
        hw = pos_img.shape[0]
        cam_tokens = einops.rearrange(fmap, "(b n) d h w -> n (h w) b d", b=batch_size, n=n_cam)
        cam_embed = self.camera_embed()
        if cam_embed is not None:
            cam_tokens = cam_tokens + cam_embed.to(cam_tokens.dtype)[:, None, None, :]
        cam_tokens = cam_tokens.reshape(n_cam * hw, batch_size, -1)
        pos_img = pos_img.repeat(n_cam, 1).unsqueeze(1)  # (N*h*w, 1, D)

        encoder_in = torch.cat([tokens_1d.to(cam_tokens.dtype), cam_tokens], dim=0)
        encoder_pos = torch.cat([pos_1d.to(pos_img.dtype), pos_img], dim=0)
        encoder_out = self.encoder(encoder_in, pos_embed=encoder_pos)
        decoder_in = torch.zeros(
            cfg.chunk_size, batch_size, cfg.dim_model, dtype=encoder_out.dtype, device=encoder_out.device
        )
        decoder_out = self.decoder(
            decoder_in,
            encoder_out,
            encoder_pos_embed=encoder_pos,
            decoder_pos_embed=self.decoder_pos_embed.weight.unsqueeze(1),
        )
        actions = self.action_head(decoder_out.transpose(0, 1))
        return actions.float(), (mu, log_sigma_x2)


class DextacActPolicy(ACTPolicy):
    """DexTac contact-aware ACT (paper Sec. III-C): action chunks of [Δq, F_d, C_d], loss eq. 5."""

    config_class = DextacActConfig
    name = "dextac_act"

    def __init__(self, config: DextacActConfig, dataset_meta=None, **kwargs):
        from lerobot_dextac.lerobot_compat import adapt_lerobot_for_dextac_act

        PreTrainedPolicy.__init__(self, config)
        config.validate_features()
        # lerobot-train hands ``dataset.meta.stats`` to the processors, also as an override when fine-tuning
        # from --policy.path; its action stats describe absolute joint positions. They become the stats of
        # this policy's [Δq, F, CoP] targets, so every path normalizes the targets the same way; and action
        # chunks are read without formatting whole rows (see lerobot_compat).
        adapt_lerobot_for_dextac_act(
            dataset_meta,
            lambda: dextac_action_stats(config, dataset_meta.stats, dataset_meta)[ACTION],
            fast_chunk_queries=config.fast_chunk_queries,
        )
        self.config = config
        self.model = DextacAct(config)
        self.register_buffer(
            "loss_weights", torch.tensor(config.action_loss_weights, dtype=torch.float32), persistent=False
        )
        if config.temporal_ensemble_coeff is not None:
            self.temporal_ensembler = ACTTemporalEnsembler(config.temporal_ensemble_coeff, config.chunk_size)
        # The frozen inference copy is kept out of the module tree so it is never saved or trained.
        self.__dict__["_fast_model"] = None
        self.__dict__["_fast_compiled"] = None
        self.__dict__["_fast_key"] = None
        self.__dict__["_compile_failed"] = False
        self.reset()

    # ---- batches ---------------------------------------------------------------------------
    def _model_batch(self, batch: dict[str, Tensor]) -> dict[str, Tensor]:
        batch = dict(batch)  # shallow copy: the caller's dict is left as it was
        missing = [image_key(c) for c in self.config.cameras if image_key(c) not in batch]
        if missing:
            raise KeyError(f"dextac_act batch lacks {missing}; it reads {list(self.config.image_features)}")
        batch[OBS_IMAGE_STACK] = torch.stack([batch[image_key(c)] for c in self.config.cameras], dim=1)
        return batch

    # ---- training ----------------------------------------------------------------------------
    def forward(self, batch: dict[str, Tensor]) -> tuple[Tensor, dict]:
        """Eq. 5: masked L1 over the chunk (per-group weighted) + kl_weight * KL. Padded frames do not count,
        nor the CoP of a frame without contact (the preprocessor's mask, ``TARGET_MASK_KEY``): its CoP is
        the defined no-contact value, not a location to learn."""
        batch = self._model_batch(batch)
        actions_hat, (mu, log_sigma_x2) = self.model(batch)
        abs_err = (actions_hat - batch[ACTION]).abs()  # (B, chunk, 20), normalized units
        frames = (~batch["action_is_pad"]).unsqueeze(-1).expand_as(abs_err)
        counted = frames
        if TARGET_MASK_KEY in batch:  # absent only with processors saved before the mask existed
            counted = counted & batch[TARGET_MASK_KEY].to(counted.device)
        # Every dim is divided by the unpadded frames (not by its own count), so the mean over ranks of a
        # split batch stays the loss of the whole batch: a skipped CoP adds nothing, and counts as a frame.
        n_frames = frames[..., 0].sum().clamp_min(1).to(abs_err.dtype)
        per_dim = (abs_err * counted.to(abs_err.dtype)).sum(dim=(0, 1)) / n_frames  # (20,)
        l1_loss = (per_dim * self.loss_weights).sum() / self.loss_weights.sum()
        loss_dict = {"l1_loss": l1_loss.item()}
        for group in ACTION_GROUPS:
            loss_dict[f"l1_{group}"] = per_dim[self.config.action_group_slices[group]].mean().item()
        loss = l1_loss
        if self.config.use_vae and mu is not None:
            kld = (-0.5 * (1 + log_sigma_x2 - mu.pow(2) - log_sigma_x2.exp())).sum(-1).mean()
            loss_dict["kld_loss"] = kld.item()
            loss = l1_loss + self.config.kl_weight * kld
        return loss, loss_dict

    # ---- inference ---------------------------------------------------------------------------
    def _weights_key(self) -> tuple:
        # In-place updates (optimizer steps, load_state_dict) bump _version; moves change data_ptr.
        tensors = itertools.chain(self.model.parameters(), self.model.buffers())
        return tuple((t.data_ptr(), t._version) for t in tensors)

    def _inference_model(self) -> nn.Module:
        if not self.config.fast_inference:
            return self.model
        key = self._weights_key()
        if self._fast_model is None or self._fast_key != key:
            fast = copy.deepcopy(self.model).eval()
            fold_frozen_batchnorm(fast.backbone)
            fast.to(dtype=cpu_inference_dtype(self.config.inference_dtype))
            if self.config.channels_last:
                fast.backbone.to(memory_format=torch.channels_last)
            fast.requires_grad_(False)
            fast._img_pos_cache = {}
            self.__dict__["_fast_model"] = fast
            self.__dict__["_fast_compiled"] = None
            self.__dict__["_fast_key"] = key
        return self._fast_model

    def _compiled_inference_model(self, fast: nn.Module, device: torch.device):
        """torch.compile'd ``fast`` (compiled lazily by torch at its first call), or None when
        compiling is off, not on CPU, or failed before in this process."""
        if not self.config.compile_inference or device.type != "cpu" or self._compile_failed:
            return None
        if self._fast_compiled is None:
            self.__dict__["_fast_compiled"] = torch.compile(fast, dynamic=False)
            logger.info(
                "dextac_act: the inference copy is torch.compile'd; the first prediction per input shape "
                "compiles it (tens of seconds; --policy.compile_inference=false skips this)"
            )
        return self._fast_compiled

    @torch.no_grad()
    def predict_action_chunk(self, batch: dict[str, Tensor]) -> Tensor:
        """(B, chunk, 20) normalized [Δq, F_d, C_d] chunk (the postprocessor turns Δq back into joint
        positions anchored at this observation's joint angles)."""
        self.eval()
        batch = self._model_batch(batch)
        model = self._inference_model()
        if model is self.model:
            return model(batch)[0]
        dtype = next(model.parameters()).dtype
        model_batch = {OBS_STATE: batch[OBS_STATE].to(dtype), OBS_IMAGE_STACK: batch[OBS_IMAGE_STACK].to(dtype)}
        compiled = self._compiled_inference_model(model, model_batch[OBS_STATE].device)
        if compiled is not None:
            try:
                # freezing: weights become graph constants, so inductor folds them into prepacked oneDNN
                # conv/linear kernels with the ReLUs and adds fused in. It is read when torch compiles,
                # lazily inside the call (torch.compile's options= does not reach it).
                import torch._inductor.config as inductor_config

                with inductor_config.patch(freezing=True):
                    return compiled(model_batch)[0]
            except Exception as err:  # noqa: BLE001 - e.g. no C++ compiler: the eager copy still works
                logger.warning(
                    "dextac_act: torch.compile of the inference copy failed (%s: %s); predicting with the "
                    "eager copy from now on", type(err).__name__, str(err).splitlines()[0] if str(err) else ""
                )
                self.__dict__["_compile_failed"] = True
                self.__dict__["_fast_compiled"] = None
        return model(model_batch)[0]

    @torch.no_grad()
    def select_action(self, batch: dict[str, Tensor]) -> Tensor:
        if self.config.temporal_ensemble_coeff is not None and self.config.delta_q_actions:
            # Chunks predicted at different ticks hold Δq relative to different joint angles: they can
            # only be averaged after conversion to absolute positions, i.e. after the postprocessor.
            raise NotImplementedError(
                "temporal ensembling of relative Δq chunks cannot run inside select_action; use "
                "lerobot_dextac.policies.dextac_act.DextacActionScheduler (ensembles absolute chunks)"
            )
        if self.config.temporal_ensemble_coeff is not None:
            return super().select_action(batch)
        # No self.eval() per tick as ACT does: it walks all ~190 modules (0.7 ms a tick on the EPYC) though
        # popping the queue runs no layer; predict_action_chunk switches to eval before it predicts.
        if len(self._action_queue) == 0:
            # ACT's queue, with every action tagged by its chunk: the postprocessor anchors Δq at the
            # joints of the observation that predicted the chunk, whatever else the caller resets.
            chunk = self.predict_action_chunk(batch)[:, : self.config.n_action_steps]
            chunk_id = new_chunk_id()
            self._action_queue.extend(tag_chunk(action, chunk_id) for action in chunk.transpose(0, 1))
        return self._action_queue.popleft()


class DextacActionScheduler:
    """Runs a dextac_act policy at control rate with its processors: predicts a chunk, converts it to
    absolute joint positions (+F_d, C_d) with the postprocessor, then serves it action by action
    (queue of ``n_action_steps``) or through ACT's temporal ensembler, in absolute units."""

    def __init__(self, policy: DextacActPolicy, preprocessor, postprocessor):
        self.policy = policy
        self.preprocessor = preprocessor
        self.postprocessor = postprocessor
        cfg = policy.config
        self.ensembler = (
            ACTTemporalEnsembler(cfg.temporal_ensemble_coeff, cfg.chunk_size)
            if cfg.temporal_ensemble_coeff is not None
            else None
        )
        self.reset()

    def reset(self) -> None:
        self.policy.reset()
        self.preprocessor.reset()
        self.postprocessor.reset()
        self._queue: list[Tensor] = []
        if self.ensembler is not None:
            self.ensembler.reset()

    def predict_chunk(self, observation: dict) -> Tensor:
        """(B, chunk, 20) absolute chunk [q (rad), F (N), CoP (mm)] for one observation."""
        chunk = self.policy.predict_action_chunk(self.preprocessor(observation))
        return self.postprocessor(chunk)

    def step(self, observation: dict) -> Tensor:
        """(B, 20) action for this tick."""
        if self.ensembler is not None:
            return self.ensembler.update(self.predict_chunk(observation))
        if not self._queue:
            chunk = self.predict_chunk(observation)[:, : self.policy.config.n_action_steps]
            self._queue = list(chunk.transpose(0, 1))
        return self._queue.pop(0)


__all__ = [
    "DextacAct",
    "DextacActPolicy",
    "DextacActionScheduler",
    "DextacCameraEmbedding",
    "fold_frozen_batchnorm",
    "load_backbone_weights",
]
