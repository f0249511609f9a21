"""The paper's experiments as stages: demonstrations, one training dataset, two networks, the evals.

As the paper (Experiment A, section IV): 30 taught demonstrations per size for 30, 50 and 60 mL in one
training dataset (LeRobot's ``aggregate_datasets``), the 0.5 degree sample filter, then two networks
trained on identical data for 2k steps: ``dextac_act`` (DexTac, and w/o CoP: the same network with the
controller in force mode, as the paper deploys it) and ``dextac_act`` without tactile inputs (w/o
Tactile: RGB and joints, plain position control). 20 ``lerobot-eval`` trials per size and policy
(Table I), and 20 per policy on the unseen 20 mL syringe (Table II).

Seeds: demonstrations of size S use seeds DEMO_SEED_BASE + 1000·S + k, evaluations EVAL_SEED_BASE +
1000·S + k: disjoint from each other, from the tuning seeds (< 1000) and from the physics check's seeds
(1000-1999 and their demonstrations at 1 001 000 and up).
"""

from __future__ import annotations

import json
import shutil
import sys
from dataclasses import asdict, dataclass
from pathlib import Path

from lerobot_dextac.experiments.stages import Stage

DEMO_SEED_BASE = 200_000
EVAL_SEED_BASE = 300_000
TRAIN_SIZES_ML = (30, 50, 60)
ZERO_SHOT_SIZE_ML = 20
SUITES = ("ablation", "zero_shot", "all")
NOT_IN_HASH = ("save_freq",)
TRAIN_REPO_ID = "local/dextac_experiment"


@dataclass(frozen=True)
class Scale:
    """How big a run is. ``paper`` is the paper's protocol; the others shrink every count."""

    demos_per_size: int
    demo_max_frames: int | None  # cap per demonstration (None: until its outcome is decided)
    train_steps: int
    batch_size: int
    trials_per_size: int
    zero_shot_trials: int
    episode_length_s: float
    eval_batch_size: int
    image_hw: tuple[int, int] = (96, 128)
    # torch.compile of the inference copy costs 30-45 s per eval process; it pays off only over many chunks.
    compile_inference: bool = True
    # Training checkpoints every this many steps: a stopped training resumes from the last one.
    save_freq: int = 500

    def trials(self, size_ml: int) -> int:
        """Evaluation trials at one syringe size (the unseen zero-shot size has its own count)."""
        return self.zero_shot_trials if size_ml == ZERO_SHOT_SIZE_ML else self.trials_per_size


SCALES: dict[str, Scale] = {
    # Every stage runs and writes well-formed outputs in a few minutes on 2 CPU cores (CI); says nothing
    # about success rates.
    "smoke": Scale(demos_per_size=1, demo_max_frames=45, train_steps=4, batch_size=2, trials_per_size=1,
                   zero_shot_trials=1, episode_length_s=1.0, eval_batch_size=1, image_hw=(48, 64),
                   compile_inference=False, save_freq=2),
    "small": Scale(demos_per_size=6, demo_max_frames=None, train_steps=300, batch_size=8, trials_per_size=5,
                   zero_shot_trials=5, episode_length_s=15.0, eval_batch_size=5),
    "paper": Scale(demos_per_size=30, demo_max_frames=None, train_steps=2000, batch_size=8, trials_per_size=20,
                   zero_shot_trials=20, episode_length_s=15.0, eval_batch_size=10),
}


@dataclass(frozen=True)
class PolicyRun:
    """One row of the paper's tables: which network, deployed with which controller mode."""

    label: str  # the paper's name
    key: str  # folder-safe
    network: str  # "dextac" or "no_tactile"
    controller: str


POLICIES = (
    PolicyRun("w/o Tactile", "no_tactile", "no_tactile", "position"),
    PolicyRun("w/o CoP", "no_cop", "dextac", "force"),
    PolicyRun("DexTac", "dextac", "dextac", "force_cop"),
)
NETWORK_CONFIGS = {"dextac": "dextac_act.yaml", "no_tactile": "dextac_act_no_tactile.yaml"}


def _bin(name: str) -> str:
    """A console script of this environment (the one running this code)."""
    path = Path(sys.executable).parent / name
    if not path.exists():
        raise FileNotFoundError(
            f"{name} not found beside {sys.executable}: install lerobot_robot_dextac (make install)"
        )
    return str(path)


def _config_dir() -> Path:
    """The packaged policy configs (``lerobot_dextac/configs/policy``; ``configs/`` in the repository links there)."""
    here = Path(__file__).resolve().parents[1] / "configs" / "policy"
    if not here.is_dir():
        raise FileNotFoundError(f"policy configs not found at {here}")
    return here


def _info(root: Path) -> dict | None:
    try:
        return json.loads((root / "meta" / "info.json").read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


def demo_seeds(size_ml: int, n: int) -> list[int]:
    return [DEMO_SEED_BASE + 1000 * size_ml + k for k in range(n)]


def eval_seeds(size_ml: int, n: int) -> list[int]:
    return [EVAL_SEED_BASE + 1000 * size_ml + k for k in range(n)]


def eval_sizes(suite: str) -> list[int]:
    return {
        "ablation": list(TRAIN_SIZES_ML),
        "zero_shot": [ZERO_SHOT_SIZE_ML],
        "all": [*TRAIN_SIZES_ML, ZERO_SHOT_SIZE_ML],
    }[suite]


def build_stages(suite: str, scale_name: str, out: Path, workers: int = 1) -> list[Stage]:
    """Every stage of one run, in order (each stage's config holds the hashes of those it reads).
    ``workers``: processes per demos and eval stage, each taking a range of the seeds (the demos merged
    with LeRobot's aggregate, the evals with :func:`..envs.eval_merge.merge_eval_outputs`). Not in any
    stage's hash: every episode depends on its seed alone, so the outputs do not depend on it."""
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if suite not in SUITES:
        raise ValueError(f"unknown suite {suite!r}; allowed: {', '.join(SUITES)}")
    if scale_name not in SCALES:
        raise ValueError(f"unknown scale {scale_name!r}; allowed: {', '.join(SCALES)}")
    scale = SCALES[scale_name]
    # Every scale field that can change a result is in each stage's configuration hash; how often a
    # training checkpoints cannot, so a run made before that field existed stays reusable.
    # The physics version too: a stage made on other physics (another MuJoCo, another constant) is refused,
    # never reused, so one run's tables never mix two physics.
    from lerobot_dextac.sim.physics_version import physics_version

    common = {"scale": {k: v for k, v in asdict(scale).items() if k not in NOT_IN_HASH},
              "physics_version": physics_version()}
    demo_stages = _demo_stages(scale, common, workers)
    dataset = _dataset_stage(scale, common, out, demo_stages)
    train_stages = _train_stages(scale, common, out, dataset)
    return [*demo_stages, dataset, *train_stages.values(), *_eval_stages(suite, scale, common, out, workers,
                                                                           train_stages)]


def _demo_stages(scale: Scale, common: dict, workers: int) -> list[Stage]:
    """1. Taught demonstrations, one dataset per size."""
    demo_stages = []
    for size in TRAIN_SIZES_ML:
        seeds = demo_seeds(size, scale.demos_per_size)
        cfg = {**common, "size_ml": size, "seeds": seeds}

        def run_demos(d: Path, st: Stage, size=size, seeds=seeds):
            h, w = scale.image_hw
            cmd = [
                _bin("lerobot-dextac-demos"),
                f"--sizes=[{size}]",
                f"--dataset.num_episodes={len(seeds)}",
                f"--dataset.root={d / f'dextac_{size}ml'}",
                f"--seed={seeds[0]}",
                f"--image_hw=[{h},{w}]",
                f"--workers={workers}",
            ]
            if scale.demo_max_frames is not None:
                cmd += [f"--max_frames={scale.demo_max_frames}"]
            st.sh(cmd, d / "log.txt")

        n_seeds = len(seeds)

        def check_demos(d: Path, size=size, n=n_seeds):
            info = _info(d / f"dextac_{size}ml")
            if info is None:
                return "no dataset"
            return "" if info.get("total_episodes") == n else f"{info.get('total_episodes')} episodes, {n} wanted"

        st = Stage(
            f"demos_{size}ml",
            cfg,
            run_demos,
            check_demos,
            seeds=seeds,
            cost_s=len(seeds) * (8.0 if scale.demo_max_frames else 30.0) + 10.0,
        )
        demo_stages.append(st)
    return demo_stages



def _dataset_stage(scale: Scale, common: dict, out: Path, demo_stages: list[Stage]) -> Stage:
    """2. One training dataset: LeRobot's aggregate of the sizes, then the paper's 0.5 degree filter."""
    ds_cfg = {**common, "inputs": [s.hash for s in demo_stages], "threshold_deg": 0.5}

    def run_dataset(d: Path, st: Stage):
        from lerobot_dextac.datasets.sample_filter import filter_dataset
        from lerobot_dextac.lerobot_compat import aggregate_datasets  # LeRobot's, arrays kept (see there)

        roots = [out / f"demos_{s}ml" / f"dextac_{s}ml" for s in TRAIN_SIZES_ML]
        # concatenate_data=False: LeRobot 0.6.1 packs parquet shards with pandas.concat, which fails on our
        # (415, 3) marker arrays ("PandasArrayExtensionDtype has no attribute 'v'"); one parquet per source
        # file is the same dataset. Upstream fix: concatenate with pyarrow (pa.concat_tables) instead.
        aggregate_datasets(
            [f"local/dextac_{s}ml" for s in TRAIN_SIZES_ML],
            "local/dextac_merged",
            roots=roots,
            aggr_root=d / "merged",
            concatenate_data=False,
        )
        summary = filter_dataset(d / "merged", d / "train", 0.5, "local/dextac_merged", TRAIN_REPO_ID)
        shutil.rmtree(d / "merged")  # the filtered copy is what trains; the sources stay in demos_*
        (d / "filter_summary.json").write_text(json.dumps(summary, indent=1, default=str))
        st.commands.append(["python", "-c", "aggregate_datasets(...) + filter_dataset(..., 0.5 deg)"])

    def check_dataset(d: Path):
        info = _info(d / "train")
        want = scale.demos_per_size * len(TRAIN_SIZES_ML)
        if info is None:
            return "no training dataset"
        return "" if info.get("total_episodes") == want else f"{info.get('total_episodes')} episodes, {want} wanted"

    dataset = Stage("dataset", ds_cfg, run_dataset, check_dataset, cost_s=20.0 + 2.0 * scale.demos_per_size)
    return dataset



def _train_stages(scale: Scale, common: dict, out: Path, dataset: Stage) -> dict[str, Stage]:
    """3. Two networks on the same data."""
    train_stages = {}
    for network, yaml in NETWORK_CONFIGS.items():
        cfg = {**common, "input": dataset.hash, "config_file": yaml, "config_text": (_config_dir() / yaml).read_text()}

        def run_train(d: Path, st: Stage, yaml=yaml):
            last = d / "train" / "checkpoints" / "last" / "pretrained_model" / "train_config.json"
            if last.is_file():  # a training that stopped part way: LeRobot's own resume from its checkpoint
                cmd = [_bin("lerobot-train"), f"--config_path={last}", "--resume=true"]
            else:
                if (d / "train").exists():
                    shutil.rmtree(d / "train")  # stopped before its first checkpoint: lerobot-train starts anew
                cmd = [
                    _bin("lerobot-train"),
                    f"--config_path={_config_dir() / yaml}",
                    f"--dataset.repo_id={TRAIN_REPO_ID}",
                    f"--dataset.root={out / 'dataset' / 'train'}",
                    f"--output_dir={d / 'train'}",
                    f"--steps={scale.train_steps}",
                    f"--batch_size={scale.batch_size}",
                    f"--save_freq={scale.save_freq}",
                    f"--log_freq={max(1, min(50, scale.train_steps))}",
                    f"--policy.image_hw=[{scale.image_hw[0]},{scale.image_hw[1]}]",
                    "--num_workers=0",
                    "--wandb.enable=false",
                    "--seed=1000",
                ]
            st.sh(cmd, d / "log.txt")

        def check_train(d: Path):
            final = d / "train" / "checkpoints" / f"{scale.train_steps:06d}" / "pretrained_model"
            missing = [n for n in ("config.json", "model.safetensors") if not (final / n).is_file()]
            return f"final checkpoint {final.parent.name} lacks {missing}" if missing else ""

        st = Stage(
            f"train_{network}",
            cfg,
            run_train,
            check_train,
            seeds=[1000],
            resumable=True,
            cost_s=30.0 + scale.train_steps * scale.batch_size * 0.17,
        )
        train_stages[network] = st
    return train_stages


def _eval_stages(suite: str, scale: Scale, common: dict, out: Path, workers: int,
                 train_stages: dict[str, Stage]) -> list[Stage]:
    """4. lerobot-eval per policy and size."""
    stages: list[Stage] = []
    for policy in POLICIES:
        for size in eval_sizes(suite):
            seeds = eval_seeds(size, scale.trials(size))
            train = train_stages[policy.network]
            cfg = {**common, "input": train.hash, "policy": asdict(policy), "size_ml": size, "seeds": seeds}

            def run_eval(d: Path, st: Stage, policy=policy, size=size, seeds=seeds, network=policy.network):
                from lerobot_dextac.envs.eval_merge import merge_eval_outputs
                from lerobot_dextac.seed_ranges import split_seeds

                ckpt = (
                    out / f"train_{network}" / "train" / "checkpoints" / f"{scale.train_steps:06d}" / "pretrained_model"
                )
                base = [
                    _bin("lerobot-eval"),
                    f"--policy.path={ckpt}",
                    "--policy.device=cpu",
                    f"--policy.compile_inference={str(scale.compile_inference).lower()}",
                    "--env.type=dextac_syringe",
                    f"--env.syringe_ml={size}",
                    f"--env.controller={policy.controller}",
                    f"--env.observation_height={scale.image_hw[0]}",
                    f"--env.observation_width={scale.image_hw[1]}",
                    f"--env.tactile_height={scale.image_hw[0]}",
                    f"--env.tactile_width={scale.image_hw[1]}",
                    f"--env.episode_length_s={scale.episode_length_s}",
                ]

                def part(seed: int, n: int, output_dir: Path) -> list[str]:
                    return base + [
                        f"--eval.n_episodes={n}",
                        f"--eval.batch_size={min(scale.eval_batch_size, n)}",
                        f"--seed={seed}",
                        f"--output_dir={output_dir}",
                    ]

                ranges = split_seeds(seeds[0], len(seeds), workers)
                if len(ranges) == 1:
                    st.sh(part(seeds[0], len(seeds), d / "eval"), d / "log.txt")
                    return
                dirs = [d / "parts" / f"seed{s}" for s, _ in ranges]
                st.sh_side_by_side(
                    [part(s, n, o) for (s, n), o in zip(ranges, dirs, strict=False)],
                    [d / f"log_seed{s}.txt" for s, _ in ranges],
                )
                merge_eval_outputs(dirs, d / "eval")
                st.commands.append(["lerobot-dextac-merge-eval", f"--output_dir={d / 'eval'}", *map(str, dirs)])

            def check_eval(d: Path, seeds=seeds):
                records = read_outcomes(d)
                got = sorted(r["seed"] for r in records)
                if not (d / "eval" / "eval_info.json").is_file():
                    return "no eval_info.json"
                return "" if got[: len(seeds)] == seeds else f"outcome records for seeds {got}, {seeds} wanted"

            stages.append(
                Stage(
                    f"eval_{policy.key}_{size}ml",
                    cfg,
                    run_eval,
                    check_eval,
                    seeds=seeds,
                    cost_s=15.0 + len(seeds) * scale.episode_length_s * 1.5,
                )
            )
    return stages


def read_outcomes(stage_dir: Path) -> list[dict]:
    """The env's per-episode outcome records of one eval stage, in seed order (lerobot-eval may run surplus
    episodes in a last, partly used batch; those are the highest seeds)."""
    from lerobot_dextac.envs.eval_merge import outcome_records

    return outcome_records(stage_dir / "eval")
