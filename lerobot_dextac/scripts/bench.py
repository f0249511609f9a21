"""``lerobot-dextac-bench``: speed of each part, on this machine.

draccus flags, as LeRobot's CLIs. Each section is selected by its own flag; with none selected, the bench
runs ``--sim=true --controller=true --stereo=true``. A section's settings are ``--<section>_options.*``:

  --sim=true         one 30 Hz control step of the simulation, split into its parts, at the default and
                     the paper's image resolution, and the real-time factor (one core);
  --controller=true  one tactile-controller step for three fingers (Pinocchio FK, Jacobians, IK);
  --stereo=true      BioTip marker tracking on 640x480 stereo pairs, ms per sensor (one core);
  --policy=true      dextac_act vs stock ACT: training samples/s and chunk prediction ms, side by side;
  --train_e2e=ROOT   lerobot-train end to end (data loading included) on a recorded dataset, stock
                     act vs dextac_act, per DataLoader worker count;
  --eval=CKPT        lerobot-eval trials per minute of a trained policy at several batch sizes, sync and
                     async vector envs;
  --storage=true     dataset storage: PNG against LeRobot video settings (bytes per demonstration, marker
                     dots in decoded tactile frames, sample decode time, lerobot-train samples/s);
  --demos=true       lerobot-dextac-demos' real-time factor per storage, against LeRobot's writer as it is
                     and the simulation alone.

Examples:

    lerobot-dextac-bench --json=outputs/bench.json
    lerobot-dextac-bench --policy=true --policy_options.rounds=3
    lerobot-dextac-bench --train_e2e=data/demos/dextac_30ml --train_e2e_options.num_workers='[0,2]'
    lerobot-dextac-bench --storage=true --storage_options.settings='[av1_crf30_g10]' --storage_options.train_steps=0
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dextac.bench.cli_bench import EvalBenchOptions, TrainE2EBenchOptions
from lerobot_dextac.bench.demos_bench import DemosBenchOptions
from lerobot_dextac.bench.launch_bench import LaunchBenchOptions
from lerobot_dextac.bench.policy_bench import PolicyBenchOptions
from lerobot_dextac.bench.sim_bench import SimBenchOptions
from lerobot_dextac.bench.storage_bench import StorageBenchOptions
from lerobot_dextac.scripts._args import parse_cli

PROG = "lerobot-dextac-bench"


@dataclass
class BenchConfig:
    """Speed of each part on this machine. Select sections with their flags (none selected: --sim=true
    --controller=true --stereo=true); each section's settings are its --<section>_options.* flags."""

    # Time one 30 Hz control step of the simulation, split into its parts, at 96x128 and 480x640 (one core).
    sim: bool = False
    # Time one tactile-controller step for three fingers (Pinocchio FK, Jacobians, IK).
    controller: bool = False
    # Time BioTip marker tracking on 640x480 stereo pairs, ms per sensor (one core).
    stereo: bool = False
    # Time dextac_act against stock ACT: training samples/s and chunk prediction ms, side by side.
    policy: bool = False
    # Dataset root: time lerobot-train end to end on it (data loading included), stock act vs dextac_act.
    train_e2e: Path | None = None
    # pretrained_model folder of a trained policy: time lerobot-eval trials per minute per batch size.
    eval: Path | None = None
    # Compare dataset storage, PNG against video settings: bytes, marker dots after decoding, training speed.
    storage: bool = False
    # Time lerobot-dextac-demos' real-time factor per storage, against LeRobot's writer and the simulation alone.
    demos: bool = False
    # Time starting a LeRobot command (lerobot-eval --help) as a subprocess against a fork of the preloaded server.
    launch: bool = False
    # Also write all numbers to this JSON file.
    json: Path | None = None
    # Settings of --sim.
    sim_options: SimBenchOptions = field(default_factory=SimBenchOptions)
    # Settings of --policy (both policies alike).
    policy_options: PolicyBenchOptions = field(default_factory=PolicyBenchOptions)
    # Settings of --train_e2e (lerobot-train's, both policies alike).
    train_e2e_options: TrainE2EBenchOptions = field(default_factory=TrainE2EBenchOptions)
    # Settings of --eval (lerobot-eval's).
    eval_options: EvalBenchOptions = field(default_factory=EvalBenchOptions)
    # Settings of --storage.
    storage_options: StorageBenchOptions = field(default_factory=StorageBenchOptions)
    # Settings of --demos.
    demos_options: DemosBenchOptions = field(default_factory=DemosBenchOptions)
    # Settings of --launch.
    launch_options: LaunchBenchOptions = field(default_factory=LaunchBenchOptions)

    def __post_init__(self) -> None:
        if self.train_e2e is not None and not Path(self.train_e2e).is_dir():
            raise ValueError(f"--train_e2e must be the folder of a recorded LeRobot dataset, got {self.train_e2e} "
                             "(no such folder)")

    def selected(self) -> bool:
        """Whether any section was asked for."""
        return any((self.sim, self.controller, self.stereo, self.policy, self.train_e2e is not None,
                    self.eval is not None, self.storage, self.demos, self.launch))


def main(argv: list[str] | None = None) -> int:
    cfg = parse_cli(BenchConfig, argv, PROG)
    if not cfg.selected():
        cfg.sim = cfg.controller = cfg.stereo = True
    results: dict = {}
    if cfg.sim:
        from lerobot_dextac.bench.sim_bench import run_sim_bench
        from lerobot_dextac.features import DEFAULT_IMAGE_HW, PAPER_IMAGE_HW

        for hw in (DEFAULT_IMAGE_HW, PAPER_IMAGE_HW):
            results.update(run_sim_bench(hw=hw, n_steps=cfg.sim_options.steps))
    if cfg.controller:
        from lerobot_dextac.controller.bench import run_controller_bench

        results.update(run_controller_bench())
    if cfg.stereo:
        from lerobot_dextac.tactile.bench import run_stereo_bench

        results.update(run_stereo_bench())
    if cfg.policy:
        from lerobot_dextac.bench.policy_bench import run_policy_bench

        results.update(run_policy_bench(cfg.policy_options))
    if cfg.train_e2e is not None:
        from lerobot_dextac.bench.cli_bench import run_train_e2e_bench

        results.update(run_train_e2e_bench(cfg.train_e2e, cfg.train_e2e_options))
    if cfg.eval is not None:
        from lerobot_dextac.bench.cli_bench import run_eval_bench

        results.update(run_eval_bench(cfg.eval, cfg.eval_options))
    if cfg.storage:
        from lerobot_dextac.bench.storage_bench import run_storage_bench

        results.update(run_storage_bench(cfg.storage_options))
    if cfg.demos:
        from lerobot_dextac.bench.demos_bench import run_demos_bench

        results.update(run_demos_bench(cfg.demos_options))
    if cfg.launch:
        from lerobot_dextac.bench.launch_bench import run_launch_bench

        results.update(run_launch_bench(cfg.launch_options))
    for k, v in results.items():
        print(f"{k:<48} {v:.3f}" if isinstance(v, float) else f"{k:<48} {v}")
    if cfg.json:
        with open(cfg.json, "w") as fh:
            json.dump(results, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
