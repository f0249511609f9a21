"""``lerobot-dextac-bench``: speed of each part, on this machine.

Sections (default: --sim --controller --stereo; --policy adds the policy benchmark against stock ACT):
  --sim         one 30 Hz control step of the simulation, split into its parts, at the default and
                the paper's image resolution, and the real-time factor (one core);
  --controller  one tactile-controller step for three fingers (Pinocchio FK, Jacobians, IK);
  --stereo      BioTip marker tracking on 640x480 stereo pairs, ms per sensor (one core);
  --policy      dextac_act vs stock ACT: training samples/s and chunk prediction ms, side by side;
  --train-e2e ROOT   lerobot-train end to end (data loading included) on a recorded dataset, stock
                act vs dextac_act, per DataLoader worker count;
  --eval CKPT   lerobot-eval trials per minute of a trained policy at several batch sizes, sync and
                async vector envs;
  --storage     dataset storage: PNG against LeRobot video settings (bytes per demonstration, marker
                dots in decoded tactile frames, sample decode time, lerobot-train samples/s);
  --demos       lerobot-dextac-demos' real-time factor per storage, against LeRobot's writer as it is
                and the simulation alone.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="lerobot-dextac-bench", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--sim", action="store_true")
    p.add_argument("--controller", action="store_true")
    p.add_argument("--stereo", action="store_true")
    p.add_argument("--policy", action="store_true")
    p.add_argument("--steps", type=int, default=150, help="control steps timed in --sim")
    p.add_argument("--json", type=str, default=None, help="write all numbers to this file")
    try:
        from lerobot_dextac.bench.policy_bench import add_policy_bench_arguments
    except ImportError:
        add_policy_bench_arguments = None
    if add_policy_bench_arguments is not None:
        add_policy_bench_arguments(p)
    from lerobot_dextac.bench.cli_bench import add_cli_bench_arguments

    add_cli_bench_arguments(p)
    from lerobot_dextac.bench.storage_bench import add_storage_bench_arguments

    add_storage_bench_arguments(p)
    from lerobot_dextac.bench.demos_bench import add_demos_bench_arguments

    add_demos_bench_arguments(p)
    args = p.parse_args(argv)
    if not (args.sim or args.controller or args.stereo or args.policy or args.train_e2e or args.eval or args.storage
            or args.demos):
        args.sim = args.controller = args.stereo = True
    results: dict = {}
    if args.sim:
        from lerobot_dextac.bench.sim_bench import run_sim_bench
        from lerobot_dextac.features import DEFAULT_IMAGE_HW, PAPER_IMAGE_HW

        for hw in (DEFAULT_IMAGE_HW, PAPER_IMAGE_HW):
            results.update(run_sim_bench(hw=hw, n_steps=args.steps))
    if args.controller:
        from lerobot_dextac.controller.bench import run_controller_bench

        results.update(run_controller_bench())
    if args.stereo:
        from lerobot_dextac.tactile.bench import run_stereo_bench

        results.update(run_stereo_bench())
    if args.policy:
        from lerobot_dextac.bench.policy_bench import run_policy_bench

        results.update(run_policy_bench(args))
    if args.train_e2e:
        from lerobot_dextac.bench.cli_bench import run_train_e2e_bench

        results.update(run_train_e2e_bench(args))
    if args.eval:
        from lerobot_dextac.bench.cli_bench import run_eval_bench

        results.update(run_eval_bench(args))
    if args.storage:
        from lerobot_dextac.bench.storage_bench import run_storage_bench

        results.update(run_storage_bench(args))
    if args.demos:
        from lerobot_dextac.bench.demos_bench import run_demos_bench

        results.update(run_demos_bench(args))
    for k, v in results.items():
        print(f"{k:<48} {v:.3f}" if isinstance(v, float) else f"{k:<48} {v}")
    if args.json:
        with open(args.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
