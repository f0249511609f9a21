"""The CPU speed tricks of ``dextac_act``: layer classes swapped in place of torchvision's and PyTorch's,
each with the same parameters, buffers and state-dict keys, so checkpoints and LeRobot's loading are
untouched. ``modeling_dextac_act`` applies them; what each one buys is measured in docs/policy.md.

Training: a frozen BatchNorm that keeps the input dtype, each ResNet conv computing its frozen BatchNorm,
attention that never materialises its weights, dropout masks from 16-bit draws. Inference (the frozen
copy): conv+BN folded into the conv.
"""

from __future__ import annotations

import torch
from torch import Tensor, nn
from torchvision.ops.misc import FrozenBatchNorm2d


def frozen_bn_scale_shift(bn: FrozenBatchNorm2d) -> tuple[Tensor, Tensor]:
    """(scale, shift) per channel of a frozen BatchNorm: y = x * scale + shift."""
    scale = bn.weight * (bn.running_var + bn.eps).rsqrt()
    return scale, bn.bias - bn.running_mean * scale


def conv_bn_pairs(module: nn.Module) -> list[tuple[nn.Module, nn.Conv2d, str, FrozenBatchNorm2d]]:
    """(parent, conv, bn name, bn) of every FrozenBatchNorm2d directly after a Conv2d among its parent's
    children (ResNet's conv/bn pairs), depth first."""
    pairs = []
    children = list(module.named_children())
    for (_, prev), (name, child) in zip(children, children[1:], strict=False):
        if isinstance(child, FrozenBatchNorm2d) and isinstance(prev, nn.Conv2d):
            pairs.append((module, prev, name, child))
    for child in module.children():
        pairs += conv_bn_pairs(child)
    return pairs


class DtypeKeepingFrozenBatchNorm2d(FrozenBatchNorm2d):
    """FrozenBatchNorm2d whose output keeps the input dtype. Torchvision's multiplies by a float32
    scale, which under bf16 autocast turns every activation back to float32 and makes the next conv
    cast it again (copies dominated the CPU training step)."""

    def forward(self, x: Tensor) -> Tensor:
        scale, bias = frozen_bn_scale_shift(self)
        return x * scale.to(x.dtype).view(1, -1, 1, 1) + bias.to(x.dtype).view(1, -1, 1, 1)


def use_dtype_keeping_batchnorm(module: nn.Module) -> None:
    """Swap every FrozenBatchNorm2d of ``module`` for DtypeKeepingFrozenBatchNorm2d (same buffers)."""
    for name, child in module.named_children():
        if type(child) is FrozenBatchNorm2d:
            new = DtypeKeepingFrozenBatchNorm2d(child.weight.shape[0], eps=child.eps)
            new.load_state_dict(child.state_dict())
            setattr(module, name, new)
        else:
            use_dtype_keeping_batchnorm(child)


class ConvAbsorbingFrozenBN(nn.Conv2d):
    """A Conv2d whose following FrozenBatchNorm2d is computed inside it: one conv with the weight times the
    BN scale and the BN shift as bias, recomputed every call, so training moves the conv weight exactly as
    before. Spares two activation-sized passes (multiply, add) forward and backward per pair: 7 % of a
    float32 training step on a CPU without bf16 units (docs/policy.md)."""

    def forward(self, x: Tensor) -> Tensor:
        # Not a submodule: its buffers keep their checkpoint keys.
        scale, shift = frozen_bn_scale_shift(self.__dict__["_absorbed_bn"])
        if self.bias is not None:
            shift = shift + self.bias * scale
        return self._conv_forward(x, self.weight * scale.view(-1, 1, 1, 1), shift)


class AbsorbedFrozenBatchNorm2d(DtypeKeepingFrozenBatchNorm2d):
    """A FrozenBatchNorm2d whose conv computes it (ConvAbsorbingFrozenBN): passes its input through."""

    def forward(self, x: Tensor) -> Tensor:
        return x


def absorb_frozen_batchnorm(module: nn.Module) -> int:
    """Let every bias-free Conv2d directly followed by a FrozenBatchNorm2d (ResNet conv/bn pairs) compute that
    BN itself, by swapping both classes in place (same parameters, buffers and state-dict keys). Returns how
    many pairs."""
    pairs = [(conv, bn) for _, conv, _, bn in conv_bn_pairs(module) if type(conv) is nn.Conv2d]
    for conv, bn in pairs:
        conv.__class__ = ConvAbsorbingFrozenBN
        conv.__dict__["_absorbed_bn"] = bn
        bn.__class__ = AbsorbedFrozenBatchNorm2d
    return len(pairs)


class AttentionWithoutWeights(nn.MultiheadAttention):
    """nn.MultiheadAttention that never returns attention weights. ACT's layers only use the output,
    but the default need_weights=True computes and averages the full weight matrices and keeps
    PyTorch off its fused scaled-dot-product kernels. Same parameters, same outputs."""

    def forward(self, query, key, value, key_padding_mask=None, need_weights=True, attn_mask=None,
                average_attn_weights=True, is_causal=False):
        return super().forward(query, key, value, key_padding_mask=key_padding_mask, need_weights=False,
                               attn_mask=attn_mask, average_attn_weights=average_attn_weights,
                               is_causal=is_causal)


class CheapMaskDropout(nn.Dropout):
    """nn.Dropout whose mask comes from 16-bit uniform integers, four per 64-bit random draw. torch's
    CPU bernoulli_ was ~20% of a training step; this draws 4x fewer random numbers. The drop
    probability is round(p * 65536) / 65536 (within 1e-5 of p); survivors are scaled to keep the mean."""

    def forward(self, x: Tensor) -> Tensor:
        if not self.training or self.p == 0.0:
            return x
        n = x.numel()
        draws = torch.randint(-(2**63), 2**63 - 1, ((n + 3) // 4,), dtype=torch.int64, device=x.device)
        bits = draws.view(torch.int16)[:n].view(x.shape)
        n_drop = round(self.p * 65536)
        keep = bits >= (n_drop - 32768)
        return x.mul(keep).mul_(65536 / (65536 - n_drop))


def use_cheap_mask_dropout(module: nn.Module) -> None:
    """Turn every nn.Dropout under ``module`` into CheapMaskDropout, in place (no parameters)."""
    for m in module.modules():
        if type(m) is nn.Dropout:
            m.__class__ = CheapMaskDropout


def drop_attention_weights(module: nn.Module) -> int:
    """Turn every nn.MultiheadAttention under ``module`` into AttentionWithoutWeights, in place."""
    n = 0
    for m in module.modules():
        if type(m) is nn.MultiheadAttention:
            m.__class__ = AttentionWithoutWeights
            n += 1
    return n


def fold_frozen_batchnorm(module: nn.Module) -> int:
    """Fold every FrozenBatchNorm2d that directly follows a bias-free Conv2d (ResNet conv/bn pairs)
    into the conv's weight and bias, in place. Returns how many were folded."""
    pairs = conv_bn_pairs(module)
    for parent, conv, name, bn in pairs:
        scale, bias = frozen_bn_scale_shift(bn)
        conv_bias = conv.bias if conv.bias is not None else torch.zeros_like(bias)
        conv.weight.data.mul_(scale.view(-1, 1, 1, 1))
        conv.bias = nn.Parameter(conv_bias * scale + bias)
        if isinstance(conv, ConvAbsorbingFrozenBN):  # the BN is in its weights now: a plain conv again
            conv.__class__ = nn.Conv2d
            del conv.__dict__["_absorbed_bn"]
        setattr(parent, name, nn.Identity())
    return len(pairs)
