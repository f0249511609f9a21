"""``lerobot-dextac-experiments``: the paper's Tables I and II and Figs. 5-7 from learned policies.

Drives LeRobot's own commands, stage by stage (see :mod:`lerobot_dextac.experiments.suite`): taught
demonstrations (``lerobot-dextac-demos``), one aggregated and filtered training dataset, ``lerobot-train``
of ``dextac_act`` and its no-tactile ablation, ``lerobot-eval`` per policy and syringe size, then
``DIR/report.md`` with the tables beside the paper's, the figures and the per-trial records.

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
    from lerobot_dextac.experiments.stages import Runner, StageError
    from lerobot_dextac.experiments.suite import SCALES, SUITES, build_stages, eval_sizes

    p = argparse.ArgumentParser(prog="lerobot-dextac-experiments", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--suite", choices=SUITES, default="all", help="ablation (Table I), zero_shot (Table II) or all")
    p.add_argument("--scale", choices=list(SCALES), default="smoke",
                   help="smoke (minutes, checks the pipeline), small, or paper (the paper's counts)")
    p.add_argument("--out", required=True, help="run folder (created; rerun with the same folder to resume)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes per demos and eval stage, each on a range of the seeds (same results)")
    args = p.parse_args(argv)
    if args.workers < 1:
        p.error(f"--workers must be >= 1, got {args.workers}")
    os.environ.setdefault("MUJOCO_GL", "egl")
    os.environ.setdefault("HF_HUB_OFFLINE", "1")
    out = Path(args.out).resolve()
    stages = build_stages(args.suite, args.scale, out, workers=args.workers)
    try:
        records = Runner(out, stages, log=lambda m: print(m, flush=True)).run()
    except StageError as err:
        print(f"lerobot-dextac-experiments: {err}", file=sys.stderr)
        return 1
    from lerobot_dextac.experiments.report import write_report

    sizes = eval_sizes(args.suite)
    trials = {s: SCALES[args.scale].trials(s) for s in sizes}
    path = write_report(out, sizes, trials, records, args.suite, args.scale, out)
    print(f"report: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
