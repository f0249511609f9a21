"""``lerobot-dextac-replay-policy``: run the scripted teacher once (hand-by-hand teaching in the sim) and
save its action sequence as a ``dextac_replay`` checkpoint (config.json, model.safetensors and the
identity pre/post processors), loadable by ``lerobot-eval --policy.path=DIR``.

Example::

    lerobot-dextac-replay-policy --syringe_ml=30 --seed=0 --out=outputs/replay_30ml_seed0
"""

from __future__ import annotations

import logging
import sys
from dataclasses import dataclass
from pathlib import Path

from lerobot_dextac.scripts._args import parse_cli
from lerobot_dextac.task_settings import START_MODES, SYRINGE_SIZES_ML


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


@dataclass
class ReplayPolicyConfig:
    """Teach one sim episode and save its actions as a dextac_replay checkpoint (lerobot-eval --policy.path)."""

    # Checkpoint folder to write (config.json, model.safetensors, pre/post processors); required.
    out: str
    # Syringe size of the taught demo in mL, of 20, 30, 50, 60.
    syringe_ml: int = 30
    # Syringe-pose seed of the taught demo (the env's pose of lerobot-eval --seed=k).
    seed: int = 0
    # Start of the taught demo: open (Exp. A, hand open beside the syringe) or grasped (Exp. B, fingers in contact).
    start: str = "open"

    def __post_init__(self) -> None:
        if self.syringe_ml not in SYRINGE_SIZES_ML:
            raise ValueError(f"unknown syringe size --syringe_ml={self.syringe_ml}; allowed: {list(SYRINGE_SIZES_ML)}")
        if self.start not in START_MODES:
            raise ValueError(f"unknown --start={self.start!r}; allowed: {list(START_MODES)}")
        if not self.out:
            raise ValueError("--out needs a checkpoint folder, got an empty path")


def main(argv: list[str] | None = None) -> int:
    args = parse_cli(ReplayPolicyConfig, argv, "lerobot-dextac-replay-policy")
    from lerobot.utils.utils import init_logging

    init_logging()
    policy, outcome = make_replay_checkpoint(args.syringe_ml, args.seed, args.out, args.start)
    print(f"saved dextac_replay checkpoint to {args.out}: {policy.config.n_actions} actions "
          f"({policy.config.n_actions / 30:.2f} s), teacher outcome {outcome.outcome} ({outcome.reason})")
    return 0


if __name__ == "__main__":
    sys.exit(main())
