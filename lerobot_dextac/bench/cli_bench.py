"""``lerobot-dextac-bench --train_e2e=ROOT`` and ``--eval=CKPT``: what a user waits for, through LeRobot's own CLIs.

``--train_e2e=ROOT``: ``lerobot-train`` on one recorded dataset, stock ``act`` and ``dextac_act``
in turn, the same batch size and cameras, data loading, image decoding and delta-timestamp
queries included, for each ``--train_e2e_options.num_workers`` value. Per step LeRobot logs ``updt_s`` (forward,
backward, optimizer) and ``data_s`` (waiting for the next batch); end-to-end samples/s is
batch / (updt_s + data_s), median over the steps after the first two (warm-up).

``--eval=CKPT``: ``lerobot-eval`` of a trained policy on ``dextac_syringe`` at each ``--eval_options.batch_sizes``
value with sync and async vector envs (batch 1 is always sync in LeRobot). Trials per minute are over
the whole command: start-up, the first chunk's compile and the video writing included, which is what a
user waits for. Then, per ``--eval_options.processes`` value P, the same trials split by seed range over P
``lerobot-eval`` processes side by side (batch 1 each) and merged with ``lerobot-dextac-merge-eval``,
timed over the whole, and whether every seed's outcome equals the one-process batch-1 run's.
"""

from __future__ import annotations

import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dextac.bench import check_at_least
from lerobot_dextac.task_settings import SYRINGE_SIZES_ML

STEP_LINE = re.compile(r"step:(\d+) .*?updt_s:([0-9.]+) data_s:([0-9.]+)")
CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs" / "policy"
EVAL_FIRST_SEED = 1000  # figures' seeds


@dataclass
class TrainE2EBenchOptions:
    """How ``--train_e2e=ROOT`` runs ``lerobot-train`` (``--train_e2e_options.*``), both policies alike."""

    # Repo id to open the dataset at --train_e2e with (lerobot-train's --dataset.repo_id).
    repo_id: str = "local/dextac"
    # lerobot-train steps per run (its --steps); the first 2 are warm-up, not timed.
    steps: int = 8
    # Training batch size, samples per step (lerobot-train's --batch_size).
    batch_size: int = 8
    # DataLoader worker counts to try, one run of each policy per value (lerobot-train's --num_workers), e.g. '[0,2]'.
    num_workers: list[int] = field(default_factory=lambda: [0, 2])

    def __post_init__(self) -> None:
        check_at_least("train_e2e_options.steps", self.steps, 1)
        check_at_least("train_e2e_options.batch_size", self.batch_size, 1)
        check_at_least("train_e2e_options.num_workers", self.num_workers, 0)


@dataclass
class EvalBenchOptions:
    """How ``--eval=CKPT`` runs ``lerobot-eval`` on ``dextac_syringe`` (``--eval_options.*``), seeds 1000 and up."""

    # Trials per setting (lerobot-eval's --eval.n_episodes).
    num_episodes: int = 8
    # Envs per lerobot-eval batch to try (its --eval.batch_size), each with sync and, above 1, async envs.
    batch_sizes: list[int] = field(default_factory=lambda: [1, 2, 4])
    # Syringe size in mL (--env.syringe_ml); of 20, 30, 50, 60.
    syringe_ml: int = 30
    # Also split the trials over this many side-by-side lerobot-eval processes (seed ranges, merged), per
    # value; '[]': none.
    processes: list[int] = field(default_factory=lambda: [2])
    # Episode length in seconds (--env.episode_length_s); None: the env's (15 s, the paper's task).
    episode_length_s: float | None = None

    def __post_init__(self) -> None:
        if self.episode_length_s is not None and not self.episode_length_s > 0:
            raise ValueError(f"--eval_options.episode_length_s must be > 0 s, got {self.episode_length_s}")
        check_at_least("eval_options.num_episodes", self.num_episodes, 1)
        check_at_least("eval_options.batch_sizes", self.batch_sizes, 1)
        check_at_least("eval_options.processes", self.processes, 1, allow_empty=True)
        if self.syringe_ml not in SYRINGE_SIZES_ML:
            raise ValueError(f"--eval_options.syringe_ml must be one of {list(SYRINGE_SIZES_ML)}, got "
                             f"{self.syringe_ml}")


def _env() -> dict:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _train_once(policy: str, root: str | Path, options: TrainE2EBenchOptions, workers: int, out: Path,
                extra_args: tuple[str, ...] = ()) -> dict:
    """One ``lerobot-train`` run of ``policy`` on the dataset at ``root``, ``workers`` DataLoader workers."""
    common = [f"--dataset.repo_id={options.repo_id}", f"--dataset.root={root}",
              f"--batch_size={options.batch_size}", f"--steps={options.steps}", f"--num_workers={workers}",
              "--log_freq=1", "--save_checkpoint=false", "--wandb.enable=false", "--policy.push_to_hub=false",
              "--policy.device=cpu", f"--output_dir={out}"]
    if policy == "dextac_act":
        extra = [f"--config_path={CONFIG_DIR / 'dextac_act.yaml'}", "--policy.type=dextac_act"]
    else:
        # Stock ACT with the same cameras; its ImageNet weights would be downloaded (none here): random init,
        # as dextac_act gets when the weights are not in the local cache.
        extra = ["--policy.type=act", "--policy.pretrained_backbone_weights=null", "--policy.dim_model=256"]
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "lerobot.scripts.lerobot_train", *extra, *common, *extra_args],
                          capture_output=True, text=True, env=_env(), timeout=7200)
    wall = time.perf_counter() - t0
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        raise RuntimeError(f"lerobot-train {policy} failed:\n{log[-4000:]}")
    steps = [(int(s), float(u), float(d)) for s, u, d in STEP_LINE.findall(log)]
    timed = [u + d for s, u, d in steps if s > 2] or [u + d for _, u, d in steps]
    step_s = statistics.median(timed)
    return {"samples_per_s": options.batch_size / step_s, "step_s": step_s,
            "data_s": statistics.median([d for s, _, d in steps if s > 2] or [0.0]), "wall_s": wall}


def run_train_e2e_bench(root: str | Path, options: TrainE2EBenchOptions) -> dict:
    out: dict = {"train_e2e.setup": f"{root}, batch {options.batch_size}, "
                 f"{options.steps} steps, 2 warm-up steps not timed"}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in options.num_workers:
            runs = {}
            for i, policy in enumerate(("act", "dextac_act")):
                runs[policy] = _train_once(policy, root, options, workers, Path(tmp) / f"{policy}_{workers}_{i}")
            for policy, r in runs.items():
                for k, v in r.items():
                    out[f"train_e2e.workers{workers}.{policy}.{k}"] = v
            out[f"train_e2e.workers{workers}.speedup_vs_act"] = (
                runs["dextac_act"]["samples_per_s"] / runs["act"]["samples_per_s"])
    out["train_e2e.load_avg_1min_after"] = os.getloadavg()[0]
    return out


def _eval_cmd(checkpoint: str | Path, options: EvalBenchOptions, batch: int, use_async: bool, out: Path,
              seed: int = EVAL_FIRST_SEED, n: int | None = None) -> list[str]:
    return [sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={checkpoint}",
            "--policy.device=cpu", "--env.type=dextac_syringe", f"--env.syringe_ml={options.syringe_ml}",
            f"--eval.n_episodes={n or options.num_episodes}", f"--eval.batch_size={batch}",
            f"--eval.use_async_envs={str(use_async).lower()}", f"--seed={seed}", f"--output_dir={out}",
            *([] if options.episode_length_s is None else [f"--env.episode_length_s={options.episode_length_s}"])]


def _eval_once(checkpoint: str | Path, options: EvalBenchOptions, batch: int, use_async: bool, out: Path) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(_eval_cmd(checkpoint, options, batch, use_async, out), capture_output=True, text=True,
                          env=_env(), timeout=7200)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"lerobot-eval failed:\n{(proc.stdout + proc.stderr)[-4000:]}")
    return {"wall_s": wall, "trials_per_min": 60.0 * options.num_episodes / wall}


def _outcomes(out: Path) -> dict[int, str]:
    from lerobot_dextac.envs.eval_merge import outcome_records

    n = json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"]
    return {r["seed"]: r["outcome"] for r in outcome_records(out)[:n]}


def _eval_split(checkpoint: str | Path, options: EvalBenchOptions, processes: int, out: Path) -> dict:
    """The trials over ``processes`` side-by-side lerobot-eval runs (seed ranges, batch 1), merged."""
    from lerobot_dextac.envs.eval_merge import merge_eval_outputs
    from lerobot_dextac.seed_ranges import split_seeds

    ranges = split_seeds(EVAL_FIRST_SEED, options.num_episodes, processes)
    parts = [out / f"seed{s}" for s, _ in ranges]
    out.mkdir(parents=True, exist_ok=True)
    # Each part's output to a file: a pipe read only after the previous part ended would fill and stall it.
    logs = [open(out / f"seed{s}.log", "w") for s, _ in ranges]
    t0 = time.perf_counter()
    procs = [subprocess.Popen(_eval_cmd(checkpoint, options, 1, False, p, s, n), stdout=log, stderr=subprocess.STDOUT,
                              env=_env())
             for (s, n), p, log in zip(ranges, parts, logs, strict=False)]
    codes = [p.wait() for p in procs]
    for log in logs:
        log.close()
    if any(codes):
        raise RuntimeError("lerobot-eval part failed:\n" + "\n".join(
            (out / f"seed{s}.log").read_text(errors="replace")[-2000:]
            for (s, _), c in zip(ranges, codes, strict=False) if c))
    merge_eval_outputs(parts, out / "merged")
    wall = time.perf_counter() - t0
    return {"wall_s": wall, "trials_per_min": 60.0 * options.num_episodes / wall}


def run_eval_bench(checkpoint: str | Path, options: EvalBenchOptions) -> dict:
    out: dict = {
        "eval.setup": f"{checkpoint}, {options.num_episodes} trials per setting, {options.syringe_ml} mL, "
        f"seeds {EVAL_FIRST_SEED}+"
    }
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for batch in options.batch_sizes:
            for use_async in (False,) if batch == 1 else (False, True):
                name = f"eval.batch{batch}.{'async' if use_async else 'sync'}"
                r = _eval_once(checkpoint, options, batch, use_async, Path(tmp) / name)
                for k, v in r.items():
                    out[f"{name}.{k}"] = v
                if best is None or r["trials_per_min"] > best[1]:
                    best = (name, r["trials_per_min"])
        for processes in options.processes:
            name = f"eval.processes{processes}.batch1"
            r = _eval_split(checkpoint, options, processes, Path(tmp) / name)
            for k, v in r.items():
                out[f"{name}.{k}"] = v
            if 1 in options.batch_sizes:
                out[f"{name}.same_outcomes_as_one_process"] = _outcomes(Path(tmp) / name / "merged") == _outcomes(
                    Path(tmp) / "eval.batch1.sync"
                )
            if r["trials_per_min"] > best[1]:
                best = (name, r["trials_per_min"])
    out["eval.fastest"] = best[0]
    out["eval.load_avg_1min_after"] = os.getloadavg()[0]
    return out
