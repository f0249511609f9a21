"""Training, tactile sensitivity, CPU speed levers and checkpoint round trip of dextac_act."""

from __future__ import annotations

import logging

import numpy as np
import pytest
import torch
from dextac_policy_helpers import build, first_batch, training_dataset
from lerobot.policies.factory import make_pre_post_processors
from lerobot.utils.constants import OBS_STATE

from lerobot_dextac.features import FORCE_SLICE, JOINT_SLICE, TACTILE_CAMERAS
from lerobot_dextac.policies.dextac_act import DextacActPolicy
from lerobot_dextac.policies.dextac_act.configuration_dextac_act import image_key
from lerobot_dextac.policies.dextac_act.fast_layers import fold_frozen_batchnorm


def train(policy, pre, dataset, steps, lr=3e-4, batch_size=4, seed=0, distinct_batches=None):
    """Plain training loop (as lerobot-train's update_policy, without accelerate) over ``steps``
    batches (or cycling over the first ``distinct_batches``); returns the loss dicts."""
    torch.manual_seed(seed)
    loader = torch.utils.data.DataLoader(
        training_dataset(dataset, policy.config),
        batch_size=batch_size,
        shuffle=True,
        drop_last=True,
        generator=torch.Generator().manual_seed(seed),
    )
    batches = [pre(b) for _, b in zip(range(distinct_batches or steps), _cycle(loader), strict=False)]
    batches = [batches[i % len(batches)] for i in range(steps)]
    optimizer = torch.optim.Adam(policy.get_optim_params(), lr=lr)
    policy.train()
    losses = []
    for batch in batches:
        loss, info = policy.forward(batch)
        optimizer.zero_grad()
        loss.backward()
        optimizer.step()
        losses.append(info)
    return losses


def _cycle(loader):
    while True:
        yield from loader


def test_loss_falls(dextac_dataset):
    policy, pre, _ = build(dextac_dataset)
    # Default config (bf16 autocast where the CPU has bf16 units), eq. 5 loss; two batches seen five times each.
    losses = train(policy, pre, dextac_dataset, steps=10, lr=1e-3, distinct_batches=2)
    l1 = [d["l1_loss"] for d in losses]
    assert all(np.isfinite(l1)) and {"l1_delta_q", "l1_force", "l1_cop", "kld_loss"} <= set(losses[0])
    # Seeded, so deterministic up to float rounding; a policy that does not learn stays at ~1.0x.
    assert np.mean(l1[-3:]) < 0.9 * np.mean(l1[:3]), l1
    assert l1[-1] < l1[0], l1


def _observation(dataset, policy, batch_size=2):
    batch = first_batch(dataset, policy.config, batch_size=batch_size, shuffle=True, seed=3)
    return {k: v for k, v in batch.items() if k.startswith("observation.")}


def _predicted_force(policy, pre, post, obs):
    policy.reset()
    return post(policy.predict_action_chunk(pre(dict(obs))))[..., FORCE_SLICE]


def test_tactile_images_change_the_predicted_force(dextac_dataset):
    policy, pre, post = build(dextac_dataset)
    train(policy, pre, dextac_dataset, steps=2)
    obs = _observation(dextac_dataset, policy)
    zeroed = dict(obs)
    for cam in TACTILE_CAMERAS:
        zeroed[image_key(cam)] = torch.zeros_like(obs[image_key(cam)])
    force = _predicted_force(policy, pre, post, obs)
    force_zeroed = _predicted_force(policy, pre, post, zeroed)
    assert (force - force_zeroed).abs().max() > 1e-3  # newtons
    # Changing the measured force in observation.state changes nothing: the paper's state is q only.
    state_changed = dict(obs)
    state_changed[OBS_STATE] = obs[OBS_STATE].clone()
    state_changed[OBS_STATE][:, FORCE_SLICE] += 5.0
    torch.testing.assert_close(_predicted_force(policy, pre, post, state_changed), force)


def test_no_tactile_variant_has_no_tactile_inputs(dextac_dataset):
    policy, pre, post = build(dextac_dataset, use_tactile=False, use_force_correction=False, use_cop_correction=False)
    assert list(policy.config.image_features) == ["observation.images.fixed_rgb"]
    assert set(policy.config.input_features) == {OBS_STATE, "observation.images.fixed_rgb"}
    assert policy.config.state_indices == list(range(JOINT_SLICE.stop))
    assert policy.model.camera_embed.ids.shape[0] == 1
    obs = _observation(dextac_dataset, policy)
    scrambled = dict(obs)
    for cam in TACTILE_CAMERAS:
        scrambled[image_key(cam)] = torch.rand_like(obs[image_key(cam)])
    scrambled[OBS_STATE] = obs[OBS_STATE].clone()
    scrambled[OBS_STATE][:, FORCE_SLICE.start :] = 7.0  # measured force / CoP
    torch.testing.assert_close(
        _predicted_force(policy, pre, post, scrambled), _predicted_force(policy, pre, post, obs)
    )


def test_camera_embedding_tells_cameras_apart(dextac_dataset):
    """Swapping the (normalized) thumb and middle-finger tactile images changes the output with the
    camera embedding; without it (stock ACT) the cameras' tokens share positions and attention
    cannot tell them apart, so the output is unchanged."""
    outputs = {}
    for mode in ("factorized", "none"):
        torch.manual_seed(0)
        policy, pre, _ = build(dextac_dataset, camera_embedding=mode, fast_inference=False)
        batch = pre(_observation(dextac_dataset, policy))
        swapped = dict(batch)
        for side in ("left", "right"):
            a, b = image_key(f"thumb_tactile_{side}"), image_key(f"middle_tactile_{side}")
            swapped[a], swapped[b] = batch[b], batch[a]
        outputs[mode] = (policy.predict_action_chunk(batch), policy.predict_action_chunk(swapped))
    torch.testing.assert_close(outputs["none"][0], outputs["none"][1], atol=1e-5, rtol=1e-5)
    assert (outputs["factorized"][0] - outputs["factorized"][1]).abs().max() > 1e-3


def test_conv_bn_folding_is_exact_in_float32(dextac_dataset):
    policy, pre, _ = build(dextac_dataset, fast_inference=True, inference_dtype="float32")
    train(policy, pre, dextac_dataset, steps=1)  # BN statistics stay frozen, weights move
    obs = pre(_observation(dextac_dataset, policy))
    fast = policy.predict_action_chunk(obs)
    assert fold_frozen_batchnorm(policy._fast_model.backbone) == 0  # already folded: 20 pairs gone
    policy.config.fast_inference = False
    reference = policy.predict_action_chunk(obs)
    torch.testing.assert_close(fast, reference, atol=1e-4, rtol=1e-4)


def test_bf16_inference_within_noise(dextac_dataset):
    policy, pre, _ = build(dextac_dataset, fast_inference=True, inference_dtype="bfloat16")
    train(policy, pre, dextac_dataset, steps=2)
    obs = pre(_observation(dextac_dataset, policy))
    fast = policy.predict_action_chunk(obs)
    policy.config.fast_inference = False
    reference = policy.predict_action_chunk(obs)
    # Normalized units: 0.05 is 5% of one (pooled) std of the targets.
    assert (fast - reference).abs().max() < 0.05, (fast - reference).abs().max()


@pytest.mark.slow
def test_compiled_inference_matches_the_eager_copy(dextac_dataset):
    policy, pre, _ = build(dextac_dataset, compile_inference=True)
    train(policy, pre, dextac_dataset, steps=1)
    obs = pre(_observation(dextac_dataset, policy))
    compiled = policy.predict_action_chunk(obs)
    assert policy._fast_compiled is not None and not policy._compile_failed
    torch.testing.assert_close(policy.predict_action_chunk(obs), compiled, atol=0, rtol=0)
    policy.config.compile_inference = False
    eager = policy.predict_action_chunk(obs)
    # The eager call filled the shared copy's caches: the compiled graph must not depend on them
    # (a recompile there took 11.9 s on the tiny bench config).
    policy.config.compile_inference = True
    with torch._dynamo.config.patch(error_on_recompile=True):
        again = policy.predict_action_chunk(obs)
    assert not policy._compile_failed
    torch.testing.assert_close(again, compiled, atol=0, rtol=0)
    policy.config.compile_inference = False
    policy.config.fast_inference = False
    reference = policy.predict_action_chunk(obs)
    # Both bf16 paths stay within the same noise of the float32 network (normalized units).
    assert (compiled - reference).abs().max() < 0.05, (compiled - reference).abs().max()
    assert (compiled - eager).abs().max() < 0.05, (compiled - eager).abs().max()


def test_failed_compile_falls_back_to_the_eager_copy(dextac_dataset, monkeypatch, caplog):
    def compile_without_toolchain(module, **kwargs):
        def run(*args, **kw):
            raise RuntimeError("C++ compiler not found")

        return run

    monkeypatch.setattr(torch, "compile", compile_without_toolchain)
    policy, pre, _ = build(dextac_dataset, compile_inference=True)
    obs = pre(_observation(dextac_dataset, policy))
    with caplog.at_level(logging.WARNING):
        got = policy.predict_action_chunk(obs)
        again = policy.predict_action_chunk(obs)
    assert caplog.text.count("C++ compiler not found") == 1  # warned once, not retried
    assert policy._compile_failed
    policy.config.compile_inference = False
    torch.testing.assert_close(got, policy.predict_action_chunk(obs), atol=0, rtol=0)
    torch.testing.assert_close(again, got, atol=0, rtol=0)


def test_inference_copy_follows_weight_updates(dextac_dataset):
    policy, pre, _ = build(dextac_dataset)
    obs = pre(_observation(dextac_dataset, policy))
    before = policy.predict_action_chunk(obs)
    train(policy, pre, dextac_dataset, steps=1, lr=1e-2)
    after = policy.predict_action_chunk(obs)
    assert (after - before).abs().max() > 1e-3


def test_select_action_predicts_in_eval_mode_after_train_was_called_mid_queue(dextac_dataset):
    # select_action does not switch to eval on every tick (ACT does); the chunk prediction must.
    policy, pre, _ = build(dextac_dataset, n_action_steps=3)
    obs = pre(_observation(dextac_dataset, policy, batch_size=1))
    policy.eval()
    expected = policy.predict_action_chunk(obs)[0, :3]
    policy.reset()
    policy.train()  # dropout and the VAE path on: a chunk predicted in this mode would differ
    served = [policy.select_action(obs) for _ in range(3)]
    policy.train()
    served += [policy.select_action(obs) for _ in range(3)]  # the second chunk, after train() mid-queue
    assert not policy.training
    for got in (torch.cat(served[:3]), torch.cat(served[3:])):
        torch.testing.assert_close(got, expected, atol=1e-6, rtol=0)


def test_bf16_autocast_training_matches_float32_loss_curve(dextac_dataset):
    curves = {}
    for autocast in (False, True):
        torch.manual_seed(0)
        policy, pre, _ = build(dextac_dataset, cpu_bf16_autocast=autocast)
        losses = train(policy, pre, dextac_dataset, steps=5)
        curves[autocast] = np.array([d["l1_loss"] for d in losses])
    rel = np.abs(curves[True] - curves[False]) / curves[False]
    # Measured 0.44 % at most over the 5 steps (AMD EPYC with AVX-512 bf16, docs/policy.md): a 3x margin.
    assert rel.max() < 0.015, (curves, rel)


def test_checkpoint_reload_gives_identical_actions(dextac_dataset, tmp_path):
    policy, pre, post = build(dextac_dataset)
    train(policy, pre, dextac_dataset, steps=1)
    policy.save_pretrained(tmp_path)
    pre.save_pretrained(tmp_path)
    post.save_pretrained(tmp_path)
    loaded = DextacActPolicy.from_pretrained(tmp_path)
    pre2, post2 = make_pre_post_processors(loaded.config, pretrained_path=str(tmp_path))
    obs = _observation(dextac_dataset, policy)
    policy.reset()
    expected = post(policy.predict_action_chunk(pre(dict(obs))))
    got = post2(loaded.predict_action_chunk(pre2(dict(obs))))
    torch.testing.assert_close(got, expected, atol=0, rtol=0)
    assert loaded.config.input_features.keys() == policy.config.input_features.keys()
    assert not torch.allclose(got[..., JOINT_SLICE], torch.zeros_like(got[..., JOINT_SLICE]))


def test_imagenet_weights_from_the_cache_or_downloaded_unless_offline(tmp_path, monkeypatch, caplog):
    """Stock ACT's behaviour: torchvision fetches the weights into the torch cache; offline (HF_HUB_OFFLINE),
    with downloads turned off, or when the download fails, the backbone keeps its random init. The download
    itself is mocked: tests never reach the network."""
    import logging
    import urllib.error

    import torchvision

    from lerobot_dextac.policies.dextac_act.modeling_dextac_act import (
        cached_backbone_weights_path,
        load_backbone_weights,
    )

    monkeypatch.setattr(torch.hub, "get_dir", lambda: str(tmp_path))
    weights = "ResNet18_Weights.IMAGENET1K_V1"
    published = torchvision.models.resnet18(weights=None)
    calls = []

    def fake_download(url, *args, **kwargs):
        calls.append(url)
        return published.state_dict()

    import torchvision.models._api as weights_api  # where WeightsEnum.get_state_dict looks the download up

    monkeypatch.setattr(weights_api, "load_state_dict_from_url", fake_download)
    target = torchvision.models.resnet18(weights=None)

    monkeypatch.setenv("HF_HUB_OFFLINE", "1")
    with caplog.at_level(logging.INFO):
        assert not load_backbone_weights(target, weights)
    assert calls == [] and "HF_HUB_OFFLINE is set" in caplog.text and "IMAGENET1K_V1" in caplog.text

    monkeypatch.delenv("HF_HUB_OFFLINE")
    assert not load_backbone_weights(target, weights, download=False) and calls == []
    with caplog.at_level(logging.INFO):
        assert load_backbone_weights(target, weights)
    assert calls == [torchvision.models.get_weight(weights).url] and "downloaded to" in caplog.text
    torch.testing.assert_close(target.conv1.weight, published.conv1.weight)

    def no_network(url, *args, **kwargs):
        raise urllib.error.URLError("no route to host")

    monkeypatch.setattr(weights_api, "load_state_dict_from_url", no_network)
    with caplog.at_level(logging.WARNING):
        assert not load_backbone_weights(torchvision.models.resnet18(weights=None), weights)
    assert "downloading ResNet18_Weights.IMAGENET1K_V1 failed" in caplog.text

    cached = torchvision.models.resnet18(weights=None)
    path = cached_backbone_weights_path(weights)
    path.parent.mkdir(parents=True, exist_ok=True)
    torch.save(cached.state_dict(), path)
    monkeypatch.setenv("HF_HUB_OFFLINE", "1")  # the cache needs no network
    with caplog.at_level(logging.INFO):
        assert load_backbone_weights(target, weights)
    assert "initialized from cached" in caplog.text
    torch.testing.assert_close(target.conv1.weight, cached.conv1.weight)


def test_cheap_mask_dropout_is_dropout():
    from lerobot_dextac.policies.dextac_act.fast_layers import CheapMaskDropout

    drop = CheapMaskDropout(0.1).train()
    x = torch.ones(1000, 1000, requires_grad=True)
    y = drop(x)
    assert abs((y == 0).float().mean().item() - 0.1) < 0.002  # drop rate
    assert abs(y.mean().item() - 1.0) < 0.005  # survivors rescaled: mean kept
    y.sum().backward()
    assert torch.equal(x.grad == 0, y == 0)
    assert torch.equal(drop.eval()(x), x)


def test_convs_absorbing_their_frozen_batchnorm_train_as_the_pairs_do(dextac_dataset):
    """ConvAbsorbingFrozenBN computes conv -> FrozenBatchNorm as one conv: the same loss and gradients as the
    separate pair in float32, and the checkpoint keeps the BN buffers under their own names."""
    import copy

    from torch import nn

    from lerobot_dextac.policies.dextac_act.fast_layers import (
        ConvAbsorbingFrozenBN,
        DtypeKeepingFrozenBatchNorm2d,
    )

    policy, pre, _ = build(dextac_dataset, cpu_bf16_autocast=False)
    convs = [m for m in policy.model.backbone.modules() if isinstance(m, ConvAbsorbingFrozenBN)]
    assert len(convs) == 20  # every conv/bn pair of the ResNet-18
    pairs = copy.deepcopy(policy)
    for m in pairs.model.backbone.modules():
        if isinstance(m, ConvAbsorbingFrozenBN):
            m.__dict__.pop("_absorbed_bn").__class__ = DtypeKeepingFrozenBatchNorm2d
            m.__class__ = nn.Conv2d
    assert policy.state_dict().keys() == pairs.state_dict().keys()
    assert "model.backbone.layer1.0.bn1.running_var" in policy.state_dict()
    with torch.no_grad():  # BN statistics that are not the identity, so the scale matters
        for a, b in zip(policy.model.backbone.modules(), pairs.model.backbone.modules(), strict=True):
            if isinstance(b, DtypeKeepingFrozenBatchNorm2d):
                g = torch.Generator().manual_seed(a.weight.numel())
                for name in ("weight", "bias", "running_mean"):
                    getattr(a, name).add_(0.2 * torch.randn(a.weight.shape, generator=g))
                    getattr(b, name).copy_(getattr(a, name))
    batch = pre(first_batch(dextac_dataset, policy.config))
    losses = []
    for p in (policy, pairs):
        p.train()
        torch.manual_seed(0)  # the same dropout masks and VAE noise
        loss, _ = p.forward(dict(batch))
        loss.backward()
        losses.append(loss)
    torch.testing.assert_close(losses[0], losses[1], rtol=1e-5, atol=1e-6)
    grads = [dict(p.model.backbone.named_parameters())["layer2.0.conv1.weight"].grad for p in (policy, pairs)]
    torch.testing.assert_close(grads[0], grads[1], rtol=1e-4, atol=1e-6)
