"""``lerobot-dextac-experiments``: the paper's four experiments from learned policies, and robustness curves.

Drives LeRobot's own commands, stage by stage (see :mod:`lerobot_dextac.experiments.suite`): taught
demonstrations (``lerobot-dextac-demos``), aggregated and filtered training datasets, ``lerobot-train``
of ``dextac_act`` and its ablations, ``lerobot-eval`` per policy, syringe size and perturbation, then
``DIR/report.md`` with the tables beside the paper's, the figures and the per-trial records. The suites
(:mod:`lerobot_dextac.experiments.plan`) share their stages: what one made, another reuses.

Resumable: rerun the same command after a stop and finished stages are reused (their configuration hash
matches and their outputs check out); a stage that did not finish is redone; a stage made under another
configuration is refused. Each stage folder keeps ``stage.json`` (command, versions, seeds, wall time).

    lerobot-dextac-experiments --suite all --scale smoke --out outputs/exp_smoke
    lerobot-dextac-experiments --suite all --scale paper --out outputs/exp_paper
"""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path


def main(argv: list[str] | None = None) -> int:
    from lerobot_dextac.experiments.plan import SUITES, plan_suite
    from lerobot_dextac.experiments.stages import Runner, StageError, read_record
    from lerobot_dextac.experiments.suite import SCALES

    p = argparse.ArgumentParser(prog="lerobot-dextac-experiments", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", choices=SUITES, default="all",
                   help="ablation (Table I), zero_shot (Table II), ablation_zero_shot (both), robustness (perturbation "
                        "curves), data_efficiency (Fig. 8), tactile_only (Table III), training_seeds (a second "
                        "seed per network), or all")
    p.add_argument("--scale", choices=list(SCALES), default="smoke",
                   help="smoke (minutes, checks the pipeline), small, or paper (the paper's counts)")
    p.add_argument("--out", required=True, help="run folder (created; rerun with the same folder to resume)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes per demos and eval stage, each on a range of the seeds (same results)")
    p.add_argument("--device", default="cpu", choices=("cpu", "cuda", "mps"),
                   help="where lerobot-train and lerobot-eval run the policies (a GPU machine: cuda)")
    p.add_argument("--eval-batch-size", type=int, default=None,
                   help="envs per lerobot-eval batch (default: the scale's; same results, faster on many cores)")
    p.add_argument("--report-only", action="store_true",
                   help="run nothing: write the report of the stages that have finished (a long run, part way)")
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    if args.eval_batch_size is not None and args.eval_batch_size < 1:
        p.error(f"--eval-batch-size must be >= 1, got {args.eval_batch_size}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    out = Path(args.out).resolve()
    suite = plan_suite(args.suite, args.scale, out, workers=args.workers, device=args.device,
                       eval_batch_size=args.eval_batch_size)
    try:
        runner = Runner(out, suite.stages, log=lambda m: print(m, flush=True))
        if args.report_only:
            records = {st.name: read_record(out / st.name) for st in suite.stages if runner.status(st) == "reuse"}
            print(f"{len(records)} of {len(suite.stages)} stages have finished")
        else:
            records = runner.run()
    except StageError as err:
        print(f"lerobot-dextac-experiments: {err}", file=sys.stderr)
        return 1
    from lerobot_dextac.experiments.report import write_report

    path = write_report(suite, records, out)
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
