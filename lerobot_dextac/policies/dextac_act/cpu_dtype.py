"""Which float type dextac_act computes in on this CPU.

bf16 pays only where the CPU multiplies bf16 in hardware (Intel AMX tiles or AVX512-BF16): there it
roughly halves a training step. Elsewhere oneDNN emulates it, and on an AVX2-only AMD EPYC one
training step under bf16 autocast took 12x longer than stock float32 ACT (``lerobot-dextac-bench
--policy=true``, docs/policy.md). So the defaults ("auto") follow the CPU the policy runs on, not the one
it was trained on.
"""

from __future__ import annotations

import functools
import logging

import torch

logger = logging.getLogger(__name__)


@functools.cache
def cpu_has_native_bf16() -> bool:
    """True when this CPU has bf16 matrix units (AMX tiles or AVX512-BF16), as PyTorch detects them."""
    probes = ("_is_amx_tile_supported", "_is_avx512_bf16_supported")
    native = any(bool(getattr(torch.cpu, name, lambda: False)()) for name in probes)
    logger.info("dextac_act: this CPU %s bf16 matrix units; the 'auto' dtypes compute in %s",
                "has" if native else "has no", "bf16" if native else "float32")
    return native


def use_cpu_bf16_autocast(setting: bool | None) -> bool:
    """``cpu_bf16_autocast``: None ("auto") = on exactly where the CPU has native bf16."""
    return cpu_has_native_bf16() if setting is None else bool(setting)


def cpu_inference_dtype(setting: str) -> torch.dtype:
    """``inference_dtype``: "auto" = bfloat16 where the CPU has native bf16, float32 elsewhere."""
    if setting == "auto":
        return torch.bfloat16 if cpu_has_native_bf16() else torch.float32
    return getattr(torch, setting)
