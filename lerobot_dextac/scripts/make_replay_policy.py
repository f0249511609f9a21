"""``lerobot-dextac-replay-policy``: run the scripted teacher once (hand-by-hand teaching in the sim) and
save its action sequence as a ``dextac_replay`` checkpoint (config.json, model.safetensors and the
identity pre/post processors), loadable by ``lerobot-eval --policy.path=DIR``.

Example::

    lerobot-dextac-replay-policy --syringe-ml 30 --seed 0 --out outputs/replay_30ml_seed0
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path


def make_replay_checkpoint(syringe_ml: int, seed: int, out: str | Path, start: str = "open", device: str = "cpu"):
    """Teach one episode and save it; returns (policy, teacher outcome)."""
    from lerobot_dextac.policies.dextac_replay.configuration_dextac_replay import DextacReplayConfig
    from lerobot_dextac.policies.dextac_replay.modeling_dextac_replay import DextacReplayPolicy
    from lerobot_dextac.policies.dextac_replay.processor_dextac_replay import make_dextac_replay_pre_post_processors
    from lerobot_dextac.rollouts.episodes import run_teacher_episode
    from lerobot_dextac.sim.world import SimConfig

    demo = run_teacher_episode(SimConfig(syringe_ml=syringe_ml, seed=seed, start=start, render_images=False))
    if demo.outcome.outcome != "success":
        logging.warning("teacher demo (%s mL, seed %s) ended %s: %s; saving it anyway", syringe_ml, seed,
                        demo.outcome.outcome, demo.outcome.reason)
    cfg = DextacReplayConfig(n_actions=len(demo.actions), demo_syringe_ml=syringe_ml, demo_seed=seed,
                             demo_start=start, demo_outcome=demo.outcome.outcome, device=device)
    policy = DextacReplayPolicy(cfg)
    policy.set_actions(demo.actions)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    policy.save_pretrained(out)
    pre, post = make_dextac_replay_pre_post_processors(cfg)
    pre.save_pretrained(out)
    post.save_pretrained(out)
    return policy, demo.outcome


def main(argv: list[str] | None = None) -> int:
    from lerobot_dextac.sim.syringe import SIZES_ML
    from lerobot_dextac.task_settings import START_MODES

    p = argparse.ArgumentParser(prog="lerobot-dextac-replay-policy", description=__doc__,
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--syringe-ml", type=int, default=30, help=f"syringe size of the demo, mL, of {list(SIZES_ML)}")
    p.add_argument("--seed", type=int, default=0, help="syringe-pose seed of the demo")
    p.add_argument("--start", default="open", help=f"start state of the demo, of {list(START_MODES)}")
    p.add_argument("--out", required=True, help="checkpoint folder to write")
    args = p.parse_args(argv)
    if args.syringe_ml not in SIZES_ML:
        p.error(f"unknown syringe size {args.syringe_ml} mL; allowed: {list(SIZES_ML)}")
    if args.start not in START_MODES:
        p.error(f"unknown start {args.start!r}; allowed: {list(START_MODES)}")
    from lerobot.utils.utils import init_logging

    init_logging()
    policy, outcome = make_replay_checkpoint(args.syringe_ml, args.seed, args.out, args.start)
    print(f"saved dextac_replay checkpoint to {args.out}: {policy.config.n_actions} actions "
          f"({policy.config.n_actions / 30:.2f} s), teacher outcome {outcome.outcome} ({outcome.reason})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
