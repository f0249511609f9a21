"""``lerobot-dextac-bench --train-e2e`` and ``--eval``: what a user waits for, through LeRobot's own CLIs.

``--train-e2e ROOT``: ``lerobot-train`` on one recorded dataset, stock ``act`` and ``dextac_act``
in turn, the same batch size and cameras, data loading, image decoding and delta-timestamp
queries included, for each ``--train-num-workers`` value. Per step LeRobot logs ``updt_s`` (forward,
backward, optimizer) and ``data_s`` (waiting for the next batch); end-to-end samples/s is
batch / (updt_s + data_s), median over the steps after the first two (warm-up).

``--eval CKPT``: ``lerobot-eval`` of a trained policy on ``dextac_syringe`` at each ``--eval-batch-sizes``
value with sync and async vector envs (batch 1 is always sync in LeRobot). Trials per minute are over
the whole command: start-up, the first chunk's compile and the video writing included, which is what a
user waits for. Then, per ``--eval-processes`` value P, the same trials split by seed range over P
``lerobot-eval`` processes side by side (batch 1 each) and merged with ``lerobot-dextac-merge-eval``,
timed over the whole, and whether every seed's outcome equals the one-process batch-1 run's.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

STEP_LINE = re.compile(r"step:(\d+) .*?updt_s:([0-9.]+) data_s:([0-9.]+)")
CONFIG_DIR = Path(__file__).resolve().parents[2] / "configs" / "policy"


def add_cli_bench_arguments(parser: argparse.ArgumentParser) -> None:
    g = parser.add_argument_group("--train-e2e ROOT / --eval CKPT (through lerobot-train / lerobot-eval)")
    g.add_argument("--train-e2e", metavar="ROOT", default=None, help="dataset root for end-to-end training")
    g.add_argument("--train-repo-id", default="local/dextac", help="repo id to open it with")
    g.add_argument("--train-steps", type=int, default=8, help="lerobot-train steps per run")
    g.add_argument("--train-batch-size", type=int, default=8)
    g.add_argument("--train-num-workers", type=int, nargs="+", default=[0, 2], help="DataLoader workers tried")
    g.add_argument("--eval", metavar="CKPT", default=None, help="pretrained_model folder to evaluate")
    g.add_argument("--eval-batch-sizes", type=int, nargs="+", default=[1, 2, 4])
    g.add_argument("--eval-episodes", type=int, default=8, help="trials per setting")
    g.add_argument("--eval-syringe-ml", type=int, default=30)
    g.add_argument("--eval-processes", type=int, nargs="*", default=[2],
                   help="also split the trials over this many side-by-side processes (seed ranges), merged")


def _env() -> dict:
    return {**os.environ, "HF_HUB_OFFLINE": "1", "MUJOCO_GL": os.environ.get("MUJOCO_GL", "egl")}


def _train_once(policy: str, args, workers: int, out: Path, extra_args: tuple[str, ...] = ()) -> dict:
    common = [f"--dataset.repo_id={args.train_repo_id}", f"--dataset.root={args.train_e2e}",
              f"--batch_size={args.train_batch_size}", f"--steps={args.train_steps}", f"--num_workers={workers}",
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
    return {"samples_per_s": args.train_batch_size / step_s, "step_s": step_s,
            "data_s": statistics.median([d for s, _, d in steps if s > 2] or [0.0]), "wall_s": wall}


def run_train_e2e_bench(args) -> dict:
    out: dict = {"train_e2e.setup": f"{args.train_e2e}, batch {args.train_batch_size}, "
                 f"{args.train_steps} steps, 2 warm-up steps not timed"}
    with tempfile.TemporaryDirectory() as tmp:
        for workers in args.train_num_workers:
            runs = {}
            for i, policy in enumerate(("act", "dextac_act")):
                runs[policy] = _train_once(policy, args, workers, Path(tmp) / f"{policy}_{workers}_{i}")
            for policy, r in runs.items():
                for k, v in r.items():
                    out[f"train_e2e.workers{workers}.{policy}.{k}"] = v
            out[f"train_e2e.workers{workers}.speedup_vs_act"] = (
                runs["dextac_act"]["samples_per_s"] / runs["act"]["samples_per_s"])
    out["train_e2e.load_avg_1min_after"] = os.getloadavg()[0]
    return out


def _eval_cmd(args, batch: int, use_async: bool, out: Path, seed: int = 1000, n: int | None = None) -> list[str]:
    return [sys.executable, "-m", "lerobot.scripts.lerobot_eval", f"--policy.path={args.eval}",
            "--policy.device=cpu", "--env.type=dextac_syringe", f"--env.syringe_ml={args.eval_syringe_ml}",
            f"--eval.n_episodes={n or args.eval_episodes}", f"--eval.batch_size={batch}",
            f"--eval.use_async_envs={str(use_async).lower()}", f"--seed={seed}", f"--output_dir={out}"]


def _eval_once(args, batch: int, use_async: bool, out: Path) -> dict:
    t0 = time.perf_counter()
    proc = subprocess.run(_eval_cmd(args, batch, use_async, out), capture_output=True, text=True, env=_env(),
                          timeout=7200)
    wall = time.perf_counter() - t0
    if proc.returncode != 0:
        raise RuntimeError(f"lerobot-eval failed:\n{(proc.stdout + proc.stderr)[-4000:]}")
    return {"wall_s": wall, "trials_per_min": 60.0 * args.eval_episodes / wall}


def _outcomes(out: Path) -> dict[int, str]:
    from lerobot_dextac.envs.eval_merge import outcome_records

    n = json.loads((out / "eval_info.json").read_text())["overall"]["n_episodes"]
    return {r["seed"]: r["outcome"] for r in outcome_records(out)[:n]}


def _eval_split(args, processes: int, out: Path) -> dict:
    """The trials over ``processes`` side-by-side lerobot-eval runs (seed ranges, batch 1), merged."""
    from lerobot_dextac.envs.eval_merge import merge_eval_outputs
    from lerobot_dextac.seed_ranges import split_seeds

    ranges = split_seeds(1000, args.eval_episodes, processes)
    parts = [out / f"seed{s}" for s, _ in ranges]
    out.mkdir(parents=True, exist_ok=True)
    # Each part's output to a file: a pipe read only after the previous part ended would fill and stall it.
    logs = [open(out / f"seed{s}.log", "w") for s, _ in ranges]
    t0 = time.perf_counter()
    procs = [subprocess.Popen(_eval_cmd(args, 1, False, p, s, n), stdout=log, stderr=subprocess.STDOUT, env=_env())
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
    return {"wall_s": wall, "trials_per_min": 60.0 * args.eval_episodes / wall}


def run_eval_bench(args) -> dict:
    out: dict = {
        "eval.setup": f"{args.eval}, {args.eval_episodes} trials per setting, {args.eval_syringe_ml} mL, seeds 1000+"
    }
    best = None
    with tempfile.TemporaryDirectory() as tmp:
        for batch in args.eval_batch_sizes:
            for use_async in (False,) if batch == 1 else (False, True):
                name = f"eval.batch{batch}.{'async' if use_async else 'sync'}"
                r = _eval_once(args, batch, use_async, Path(tmp) / name)
                for k, v in r.items():
                    out[f"{name}.{k}"] = v
                if best is None or r["trials_per_min"] > best[1]:
                    best = (name, r["trials_per_min"])
        for processes in args.eval_processes:
            name = f"eval.processes{processes}.batch1"
            r = _eval_split(args, processes, Path(tmp) / name)
            for k, v in r.items():
                out[f"{name}.{k}"] = v
            if 1 in args.eval_batch_sizes:
                out[f"{name}.same_outcomes_as_one_process"] = _outcomes(Path(tmp) / name / "merged") == _outcomes(
                    Path(tmp) / "eval.batch1.sync"
                )
            if r["trials_per_min"] > best[1]:
                best = (name, r["trials_per_min"])
    out["eval.fastest"] = best[0]
    out["eval.load_avg_1min_after"] = os.getloadavg()[0]
    return out
