"""``lerobot-dextac-bench --policy=true``: dextac_act vs stock LeRobot ``act`` on this CPU, side by side.

Both policies get the same 7 cameras, image size, batch size, chunk and model width (ACT's other
defaults: 4 encoder layers, 1 decoder layer, VAE with 4 layers, feed-forward 3200) and random
normalized inputs, so the numbers are the model's cost (no data loading). Training: one forward +
backward + Adam step, samples/s. Inference: ``predict_action_chunk`` at batch 1, ms per chunk, for
dextac_act as configured (torch.compile'd frozen copy; its first call, compile included, is reported
apart) and as ``dextac_act_eager`` (same copy, compile off). The two
policies alternate step by step so bursts of load from other jobs hit both alike. Reported: medians,
bests (min time: the closest to an idle machine) and process CPU time, with the load average.
Then the ceiling (``compute_ceiling``): the network's operations over this CPU's matrix-multiply
rate, the fastest step and chunk any dense implementation could reach here, and whether the
targets fit under it.
"""

from __future__ import annotations

import os
import statistics
import time
from dataclasses import dataclass

from lerobot_dextac.bench import check_at_least
from lerobot_dextac.features import DEFAULT_IMAGE_HW

TARGET_TRAIN_SPEEDUP = 3.0  # issue 15: the model step >= 3x stock ACT
TARGET_CHUNK_MS = 20.0  # issue 15: chunk prediction <= 20 ms median at batch 1


@dataclass
class PolicyBenchOptions:
    """How ``--policy=true`` builds and times both policies (``--policy_options.*``); both get the same values."""

    # Training batch size, samples per step.
    batch_size: int = 8
    # (height, width) of every camera image in px, e.g. '[48,64]'; the default is the contract's.
    image_hw: tuple[int, int] = DEFAULT_IMAGE_HW
    # Transformer width (ACT's dim_model); a smaller one for quick checks.
    dim_model: int = 256
    # Actions per predicted chunk (ACT's chunk_size, also its n_action_steps).
    chunk_size: int = 100
    # Timed training steps per round, per policy.
    train_steps: int = 3
    # Timed chunk predictions (batch 1) per round, per policy.
    infer_iters: int = 10
    # Rounds of the policies taking turns, after one warm-up step each (more rounds, steadier medians).
    rounds: int = 2

    def __post_init__(self) -> None:
        for name in ("batch_size", "dim_model", "chunk_size", "train_steps", "infer_iters", "rounds"):
            check_at_least(f"policy_options.{name}", getattr(self, name), 1)
        if len(self.image_hw) != 2 or min(self.image_hw) < 1:
            raise ValueError(f"--policy_options.image_hw must be [height,width] in px, both >= 1, got "
                             f"{list(self.image_hw)}")


def _policies(options: PolicyBenchOptions):
    import torch
    from lerobot.configs import FeatureType, PolicyFeature
    from lerobot.policies.act.configuration_act import ACTConfig
    from lerobot.policies.act.modeling_act import ACTPolicy

    from lerobot_dextac.policies.dextac_act.configuration_dextac_act import DextacActConfig, contract_features
    from lerobot_dextac.policies.dextac_act.modeling_dextac_act import DextacActPolicy

    hw = tuple(options.image_hw)
    inputs, outputs = contract_features(hw)
    common = dict(
        input_features=inputs,
        output_features=outputs,
        dim_model=options.dim_model,
        chunk_size=options.chunk_size,
        n_action_steps=options.chunk_size,
        pretrained_backbone_weights=None,
        device="cpu",
    )
    torch.manual_seed(0)
    stock = ACTPolicy(ACTConfig(**common))
    torch.manual_seed(0)
    dextac = DextacActPolicy(DextacActConfig(**common, image_hw=hw))
    assert isinstance(inputs, dict) and all(isinstance(f, PolicyFeature) for f in inputs.values())
    n_cam = sum(f.type is FeatureType.VISUAL for f in inputs.values())
    return {"stock_act": stock, "dextac_act": dextac}, inputs, hw, n_cam


def _batch(inputs, batch_size, chunk, with_action):
    import torch

    g = torch.Generator().manual_seed(1)
    batch = {k: torch.randn(batch_size, *f.shape, generator=g) for k, f in inputs.items()}
    if with_action:
        batch["action"] = torch.randn(batch_size, chunk, 20, generator=g)
        batch["action_is_pad"] = torch.zeros(batch_size, chunk, dtype=torch.bool)
    return batch


def run_policy_bench(options: PolicyBenchOptions) -> dict:
    """Returns flat ``policy.*`` numbers: per-policy training samples/s and ms per chunk, the two
    ratios against stock ACT, and the deviation of dextac_act's fast inference from float32."""
    import torch

    policies, inputs, hw, n_cam = _policies(options)
    bs, chunk = options.batch_size, options.chunk_size
    train_batch = _batch(inputs, bs, chunk, with_action=True)
    obs = _batch(inputs, 1, chunk, with_action=False)
    load_before = os.getloadavg()[0]
    train_s, infer_s, warmup_s = _time_policies(policies, train_batch, obs, options)
    load_after = os.getloadavg()[0]

    res: dict = {
        "policy.setup": f"{n_cam} cameras {hw[0]}x{hw[1]}, batch {bs}, dim_model {options.dim_model}, "
        f"chunk {chunk}, torch threads {torch.get_num_threads()}",
    }
    res.update(_rates(train_s, infer_s, bs))
    res["policy.dextac_act.first_chunk_s_incl_compile"] = warmup_s["dextac_act"]
    res["policy.load_avg_1min_before_after"] = f"{load_before:.2f} / {load_after:.2f}"
    res.update(_inference_deviation(policies["dextac_act"], obs))
    res.update(_ceiling(policies, train_batch, obs, res))
    res["policy.target_train_3x_met"] = bool(res["policy.train_speedup_vs_act"] >= TARGET_TRAIN_SPEEDUP)
    res["policy.target_chunk_20ms_met"] = bool(res["policy.dextac_act.chunk_ms_batch1"] <= TARGET_CHUNK_MS)
    return res


def _time_policies(policies: dict, train_batch: dict, obs: dict, options: PolicyBenchOptions):
    """(wall s, this process's CPU s) of every timed training step per policy and of every chunk prediction per
    inference setting ("dextac_act_eager": the same policy and frozen copy without torch.compile), and the
    first prediction's wall time per setting (dextac_act's includes its compile). On a shared machine other
    jobs stretch the wall clock much more than the CPU time, so both are kept."""
    import torch

    optimizers = {n: torch.optim.Adam(p.parameters(), lr=1e-4) for n, p in policies.items()}
    dextac = policies["dextac_act"]

    def train_step(name):
        policy = policies[name]
        policy.train()
        t0, c0 = time.perf_counter(), time.process_time()
        loss, _ = policy.forward(train_batch)
        optimizers[name].zero_grad()
        loss.backward()
        optimizers[name].step()
        return time.perf_counter() - t0, time.process_time() - c0

    def infer(name):
        policy = policies.get(name, dextac)
        policy.eval()
        if policy is dextac:
            dextac.config.compile_inference = name == "dextac_act"
        t0, c0 = time.perf_counter(), time.process_time()
        policy.predict_action_chunk(obs)
        return time.perf_counter() - t0, time.process_time() - c0

    infer_names = [*policies, "dextac_act_eager"]
    train_s = {n: [] for n in policies}
    infer_s = {n: [] for n in infer_names}
    for name in policies:  # warm-up: oneDNN primitives, the fast inference copy
        train_step(name)
    warmup_s = {name: infer(name)[0] for name in infer_names}
    # Step by step alternation: bursts of load from other jobs then hit all policies alike.
    for _ in range(options.rounds * options.train_steps):
        for name in policies:
            train_s[name].append(train_step(name))
    for _ in range(options.rounds * options.infer_iters):
        for name in infer_names:
            infer_s[name].append(infer(name))
    return train_s, infer_s, warmup_s


def _rates(train_s: dict, infer_s: dict, batch_size: int) -> dict:
    """Medians and bests of the timings, and dextac_act's ratios against stock ACT (> 1: dextac_act faster;
    training as samples/s ours / theirs, chunks as ms theirs / ours)."""
    res: dict = {}
    for name, runs in train_s.items():
        wall = [w for w, _ in runs]
        cpu = [c for _, c in runs]
        res[f"policy.{name}.train_samples_per_s"] = batch_size / statistics.median(wall)
        res[f"policy.{name}.train_samples_per_s_best"] = batch_size / min(wall)
        res[f"policy.{name}.train_samples_per_cpu_s"] = batch_size / statistics.median(cpu)
    for name, runs in infer_s.items():
        wall = [w for w, _ in runs]
        cpu = [c for _, c in runs]
        res[f"policy.{name}.chunk_ms_batch1"] = 1000 * statistics.median(wall)
        res[f"policy.{name}.chunk_ms_batch1_min"] = 1000 * min(wall)
        res[f"policy.{name}.chunk_cpu_ms_batch1"] = 1000 * statistics.median(cpu)
    ratios = {
        "train_speedup_vs_act": ("train_samples_per_s", True),
        "train_speedup_vs_act_cpu_time": ("train_samples_per_cpu_s", True),
        "train_speedup_vs_act_best": ("train_samples_per_s_best", True),
        "chunk_speedup_vs_act_best": ("chunk_ms_batch1_min", False),
        "chunk_speedup_vs_act": ("chunk_ms_batch1", False),
        "chunk_speedup_vs_act_cpu_time": ("chunk_cpu_ms_batch1", False),
    }
    for name, (metric, higher_is_faster) in ratios.items():
        ours, theirs = res[f"policy.dextac_act.{metric}"], res[f"policy.stock_act.{metric}"]
        res[f"policy.{name}"] = ours / theirs if higher_is_faster else theirs / ours
    res["policy.chunk_speedup_vs_act_eager"] = (
        res["policy.stock_act.chunk_ms_batch1"] / res["policy.dextac_act_eager.chunk_ms_batch1"]
    )
    return res


def _inference_deviation(dextac, obs: dict) -> dict:
    """Accuracy of the inference levers (conv+BN folding, bf16, channels-last, compile) on the same weights:
    the largest deviation of the fast chunk, compiled and eager, from the float32 network's, normalized units."""
    dextac.eval()
    dextac.config.compile_inference = True
    fast_chunk = dextac.predict_action_chunk(obs)
    dextac.config.compile_inference = False
    eager_chunk = dextac.predict_action_chunk(obs)
    dextac.config.fast_inference = False
    ref_chunk = dextac.predict_action_chunk(obs)
    dextac.config.fast_inference = True
    dextac.config.compile_inference = True
    return {
        "policy.fast_inference_max_abs_dev_normalized": float((fast_chunk - ref_chunk).abs().max()),
        "policy.eager_fast_inference_max_abs_dev_normalized": float((eager_chunk - ref_chunk).abs().max()),
    }


def _ceiling(policies, train_batch, obs, res: dict) -> dict:
    """The same network's operations over this CPU's matrix-multiply rate, in the float types
    dextac_act computes in here: the fastest step and chunk any dense implementation could reach
    (``bench/compute_ceiling.py``), and whether the targets fit under it. Counted on stock ACT, whose
    layers PyTorch's counter knows (dextac_act's fused attention is the same arithmetic)."""
    import torch

    from lerobot_dextac.bench.compute_ceiling import count_gflop, gemm_gflops
    from lerobot_dextac.policies.dextac_act.cpu_dtype import cpu_inference_dtype, use_cpu_bf16_autocast

    stock, cfg = policies["stock_act"], policies["dextac_act"].config
    stock.train()

    def train_pass():
        loss, _ = stock.forward(train_batch)
        loss.backward()

    train_gflop = count_gflop(train_pass)
    stock.zero_grad(set_to_none=True)
    stock.eval()
    chunk_gflop = count_gflop(lambda: stock.predict_action_chunk(obs))
    train_dtype = torch.bfloat16 if use_cpu_bf16_autocast(cfg.cpu_bf16_autocast) else torch.float32
    infer_dtype = cpu_inference_dtype(cfg.inference_dtype)
    rates = {dt: gemm_gflops(dt) for dt in {torch.float32, train_dtype, infer_dtype}}
    step_floor_s = train_gflop / rates[train_dtype]
    chunk_floor_ms = 1000.0 * chunk_gflop / rates[infer_dtype]
    bs = len(train_batch["action"])
    out = {f"policy.cpu_gemm_gflops_{str(dt).removeprefix('torch.')}": r for dt, r in rates.items()}
    out |= {
        "policy.ceiling_dtypes_train_infer": f"{str(train_dtype).removeprefix('torch.')} / "
                                             f"{str(infer_dtype).removeprefix('torch.')}",
        "policy.network_train_gflop_per_step": train_gflop,
        "policy.network_chunk_gflop": chunk_gflop,
        "policy.dextac_act.train_step_floor_s": step_floor_s,
        "policy.dextac_act.chunk_ms_floor": chunk_floor_ms,
        # Measured against the ceiling: 1.0 would be every multiply at the big product's rate.
        "policy.dextac_act.train_fraction_of_ceiling": step_floor_s * res["policy.dextac_act.train_samples_per_s"] / bs,
        "policy.dextac_act.chunk_fraction_of_ceiling": chunk_floor_ms / res["policy.dextac_act.chunk_ms_batch1"],
        "policy.train_speedup_vs_act_ceiling": bs / res["policy.stock_act.train_samples_per_s"] / step_floor_s,
    }
    out["policy.target_train_3x_reachable"] = bool(out["policy.train_speedup_vs_act_ceiling"] >= TARGET_TRAIN_SPEEDUP)
    out["policy.target_chunk_20ms_reachable"] = bool(chunk_floor_ms <= TARGET_CHUNK_MS)
    return out
