"""``lerobot-dextac-check``: the paper's tactile ablation on the simulated hand, without learning.

Per syringe size and seed:
(a) the scripted teacher's demonstration (hand-by-hand teaching, servos off);
(b) replay of its joint trajectory with plain position control, same syringe pose;
(c) replay of joints + recorded force through the impedance offset of eq. (9), syringe moved by
    ``--offset-mm`` across the flange (random sign per seed) from where the demonstration had it;
(d) as (c) plus the CoP correction of eq. (10).
Both (c) and (d) run through the Pinocchio tactile controller. Prints the F/P/S table per size and mode.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor

import numpy as np

MODES = {"a": "teacher", "b": "position", "c": "force", "d": "force_cop"}


def shifted_config(base, offset_m: float):
    """``base`` (a SimConfig) with the syringe moved ``offset_m`` across the flange from its pose: the
    fingers still find the flange, the thumb meets the rest off-centre. The sign is drawn per seed so
    both directions are tried."""
    from lerobot_dextac.sim.syringe import sample_pose, syringe_spec
    from lerobot_dextac.sim.world import SimConfig

    sign = 1.0 if np.random.default_rng(10_000 + base.seed).random() < 0.5 else -1.0
    shift = sign * offset_m * sample_pose(syringe_spec(base.syringe_ml), base.seed).rotation[:, 1]
    return SimConfig(**{**base.__dict__, "extra_syringe_offset_m": tuple(float(v) for v in shift)})


def _check_one(size_ml: int, seed: int, offset_m: float) -> dict:
    from lerobot_dextac.sim.episodes import replay_episode, run_teacher_episode
    from lerobot_dextac.sim.world import SimConfig

    base = SimConfig(syringe_ml=size_ml, seed=seed, render_images=False)
    demo = run_teacher_episode(base)
    out = {"size_ml": size_ml, "seed": seed, "a": demo.outcome.to_dict()}
    out["b"] = replay_episode(base, demo.actions, "position").outcome.to_dict()
    moved = shifted_config(base, offset_m)
    out["c"] = replay_episode(moved, demo.actions, "force").outcome.to_dict()
    out["d"] = replay_episode(moved, demo.actions, "force_cop").outcome.to_dict()
    return out


def _table(results: list[dict], sizes: list[int]) -> str:
    from lerobot_dextac.scripts.tables import fps_table

    rows = [(f"({key}) {name}", {s: Counter(r[key]["outcome"] for r in results if r["size_ml"] == s) for s in sizes})
            for key, name in MODES.items()]
    return fps_table(rows, sizes)


def main(argv: list[str] | None = None) -> int:
    from lerobot_dextac.sim.syringe import MAX_EXTRA_OFFSET_M, SIZES_ML

    p = argparse.ArgumentParser(prog="lerobot-dextac-check", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sizes", type=int, nargs="+", default=list(SIZES_ML), help=f"syringe sizes in mL, of {list(SIZES_ML)}")
    p.add_argument("--seeds", type=int, default=20, help="number of seeds per size (0..N-1)")
    p.add_argument("--offset-mm", type=float, default=6.0, help="syringe shift for (c) and (d), mm")
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1))
    p.add_argument("--json", type=str, default=None, help="write every episode's outcome to this file")
    args = p.parse_args(argv)
    bad = [s for s in args.sizes if s not in SIZES_ML]
    if bad:
        p.error(f"unknown syringe size(s) {bad}; allowed: {list(SIZES_ML)}")
    if not 1 <= args.seeds <= 10_000:
        p.error(f"--seeds must be in [1, 10000], got {args.seeds}")
    if not 0 <= args.offset_mm <= MAX_EXTRA_OFFSET_M * 1000:
        p.error(f"--offset-mm must be in [0, {MAX_EXTRA_OFFSET_M * 1000:.0f}], got {args.offset_mm}")
    jobs = [(s, seed, args.offset_mm / 1000.0) for s in args.sizes for seed in range(args.seeds)]
    with ProcessPoolExecutor(max_workers=max(1, args.workers)) as ex:
        results = list(ex.map(_check_one, *zip(*jobs)))
    print(_table(results, args.sizes))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"offset_mm": args.offset_mm, "episodes": results}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
