"""``lerobot-dextac-estimate-stiffness``: the tactile controller's servo stiffness, estimated from
position-controlled pushes on the simulated hand (see :mod:`lerobot_dextac.controller.stiffness_estimate`).

Per syringe size and seed it replays a taught demonstration under plain position control, logs what the
real hand logs (commanded and measured joints, joint speeds, BioTip forces) and fits one scale per
finger of the model's joint stiffness. Prints each fit and the median over all runs, which is what
``TactileControllerConfig.finger_kp_scale`` holds by default. It is a calibration, so it runs on tuning
seeds (below 1000) by default.
"""

from __future__ import annotations

import json
import sys
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from lerobot_dextac.scripts._args import SizeSeedArgs, parse_cli


def _one(job: tuple[int, int]) -> dict:
    from lerobot_dextac.controller.kinematics import HandKinematics
    from lerobot_dextac.controller.stiffness_estimate import fit_kp_scale
    from lerobot_dextac.rollouts.stiffness_samples import sim_samples
    from lerobot_dextac.servo import ServoSettings

    size_ml, seed = job
    scale, used = fit_kp_scale(HandKinematics(), sim_samples(size_ml, seed), ServoSettings().torque_limit_nm)
    return {"size_ml": size_ml, "seed": seed, "scale": [None if not np.isfinite(v) else float(v) for v in scale],
            "samples": used.tolist()}


def estimate(sizes, seeds, workers: int = 2) -> tuple[list[dict], np.ndarray]:
    """(per-run fits, median scale per finger over the runs)."""
    jobs = [(s, seed) for s in sizes for seed in seeds]
    with ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
        runs = list(ex.map(_one, jobs))
    fits = np.array([[np.nan if v is None else v for v in r["scale"]] for r in runs])
    return runs, np.nanmedian(fits, axis=0)


@dataclass
class EstimateStiffnessConfig(SizeSeedArgs):
    """The controller's servo stiffness per finger, fitted to position-controlled pushes on the sim hand."""

    # Number of seeds per size, 1 to 1000 (each seed: one position-controlled replay of a taught demo).
    seeds: int = 10
    # First seed, >= 0; a calibration, so tuning seeds (below 1000) by default.
    first_seed: int = 0
    # Also write every fit (scale and samples used per finger) and the median to this JSON file.
    json: str | None = None

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= self.seeds <= 1000:
            raise ValueError(f"--seeds must be in [1, 1000], got {self.seeds}")
        if self.first_seed < 0:
            raise ValueError(f"--first_seed must be >= 0, got {self.first_seed}")


def main(argv: list[str] | None = None) -> int:
    from lerobot_dextac.features import FINGERS

    args = parse_cli(EstimateStiffnessConfig, argv, "lerobot-dextac-estimate-stiffness")
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    runs, median = estimate(args.sizes, seeds, args.workers)
    for r in runs:
        fits = zip(FINGERS, r["scale"], r["samples"], strict=True)
        print(f"{r['size_ml']} mL seed {r['seed']}: "
              + ", ".join(f"{f} {'-' if v is None else f'{v:.3f}'} ({n} samples)" for f, v, n in fits))
    print("median joint-stiffness scale: " + ", ".join(f"{f} {v:.3f}" for f, v in zip(FINGERS, median, strict=True)))
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"seeds": seeds, "sizes": args.sizes, "runs": runs, "median": median.tolist()}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
