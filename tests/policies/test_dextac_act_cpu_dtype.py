"""The "auto" float types of dextac_act follow the CPU: bf16 only where it has bf16 matrix units."""

from __future__ import annotations

import pytest
import torch
from dextac_policy_helpers import build, first_batch

from lerobot_dextac.policies.dextac_act import cpu_dtype
from lerobot_dextac.policies.dextac_act.configuration_dextac_act import DextacActConfig


@pytest.fixture
def cpu(monkeypatch):
    """Pretend the CPU has (True) or lacks (False) AMX tiles; AVX512-BF16 reported absent."""

    def set_native(native: bool):
        monkeypatch.setattr(torch.cpu, "_is_amx_tile_supported", lambda: native)
        monkeypatch.setattr(torch.cpu, "_is_avx512_bf16_supported", lambda: False)
        cpu_dtype.cpu_has_native_bf16.cache_clear()

    yield set_native
    cpu_dtype.cpu_has_native_bf16.cache_clear()


@pytest.mark.parametrize("native", [True, False])
def test_auto_follows_the_cpu_and_explicit_settings_win(cpu, native):
    cpu(native)
    assert cpu_dtype.use_cpu_bf16_autocast(None) is native
    assert cpu_dtype.cpu_inference_dtype("auto") == (torch.bfloat16 if native else torch.float32)
    for setting in (True, False):
        assert cpu_dtype.use_cpu_bf16_autocast(setting) is setting
    assert cpu_dtype.cpu_inference_dtype("float32") == torch.float32
    assert cpu_dtype.cpu_inference_dtype("bfloat16") == torch.bfloat16


def test_defaults_are_auto_and_a_bad_dtype_is_named():
    cfg = DextacActConfig()
    assert cfg.cpu_bf16_autocast is None and cfg.inference_dtype == "auto"
    with pytest.raises(ValueError, match=r"inference_dtype='float16'.*'auto', 'bfloat16', 'float32'"):
        DextacActConfig(inference_dtype="float16")


@pytest.mark.parametrize("native", [True, False])
def test_the_inference_copy_and_training_use_the_cpus_dtype(cpu, dextac_dataset, native):
    cpu(native)
    policy, pre, _ = build(dextac_dataset, compile_inference=False)
    batch = pre(first_batch(dextac_dataset, policy.config))
    policy.eval()
    policy.predict_action_chunk(batch)
    assert next(policy._fast_model.parameters()).dtype == (torch.bfloat16 if native else torch.float32)
    # Training: the backbone's activations are bf16 exactly under autocast.
    seen = []
    hook = policy.model.backbone.register_forward_hook(lambda _m, _i, out: seen.append(out["feature_map"].dtype))
    policy.train()
    policy.forward(batch)
    hook.remove()
    assert seen == [torch.bfloat16 if native else torch.float32]
