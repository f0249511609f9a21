"""The stages the suites are made of, and the paper's Experiment A (Tables I-II) built from them.

As the paper (Experiment A, section IV): 30 taught demonstrations per size for 30, 50 and 60 mL in one
training dataset (LeRobot's ``aggregate_datasets``), the 0.5 degree sample filter, then two networks
trained on identical data for 2k steps: ``dextac_act`` (DexTac, and w/o CoP: the same network with the
controller in force mode, as the paper deploys it) and ``dextac_act`` without tactile inputs (w/o
Tactile: RGB and joints, plain position control). 20 ``lerobot-eval`` trials per size and policy
(Table I), and 20 per policy on the unseen 20 mL syringe (Table II).

The factories (:func:`demo_stage`, :func:`dataset_stage`, :func:`train_stage`, :func:`eval_stage`) are what the
other suites (:mod:`.plan`) build with: a stage that two suites need is the same stage (same name, same
configuration hash), run once and reused.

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
NOT_IN_HASH = ("save_freq", "render_hw")
HASHED_WHEN_SET = ("policy_overrides",)  # in a stage's hash only when not empty: the paper's stages stay as they were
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
    # Further lerobot-train flags of every network (a smaller transformer where a run only checks the plumbing);
    # empty: the paper's network, as the policy configs give it.
    policy_overrides: tuple[str, ...] = ()
    # lerobot-eval's video frame size (--env.render_height/width), pixels; None: the env's 480x640. Videos only.
    render_hw: tuple[int, int] | None = None

    def trials(self, size_ml: int) -> int:
        """Evaluation trials at one syringe size (the unseen zero-shot size has its own count)."""
        return self.zero_shot_trials if size_ml == ZERO_SHOT_SIZE_ML else self.trials_per_size


SCALES: dict[str, Scale] = {
    # Every stage runs and writes well-formed outputs in a few minutes on 2 CPU cores (CI); says nothing
    # about success rates.
    "smoke": Scale(demos_per_size=1, demo_max_frames=45, train_steps=4, batch_size=2, trials_per_size=1,
                   zero_shot_trials=1, episode_length_s=1.0, eval_batch_size=1, image_hw=(48, 64),
                   compile_inference=False, save_freq=2, render_hw=(96, 128),
                   # The transformer of the tests' tiny network (ResNet-18 stays): a 29M-parameter checkpoint
                   # (330 MB with its optimizer state) written twice per smoke training is most of its time.
                   policy_overrides=("--policy.dim_model=32", "--policy.n_heads=2", "--policy.dim_feedforward=64",
                                     "--policy.n_encoder_layers=1", "--policy.n_vae_encoder_layers=1",
                                     "--policy.latent_dim=8")),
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


@dataclass(frozen=True)
class Plan:
    """What every suite's stages share: the scale, the hashed common configuration, the run folder, and how
    many processes a demos or eval stage uses."""

    scale_name: str
    scale: Scale
    common: dict
    out: Path
    workers: int = 1
    # Where lerobot-train and lerobot-eval run the policy ("cpu", "cuda", "mps"); not in any hash, each stage
    # record keeps its command.
    device: str = "cpu"
    # Envs per lerobot-eval batch (None: the scale's); not in any hash: every episode depends on its seed alone.
    eval_batch_size: int | None = None


DEVICES = ("cpu", "cuda", "mps")


def make_plan(scale_name: str, out: Path, workers: int = 1, device: str = "cpu",
              eval_batch_size: int | None = None) -> Plan:
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if device not in DEVICES:
        raise ValueError(f"unknown device {device!r}; allowed: {', '.join(DEVICES)}")
    if eval_batch_size is not None and eval_batch_size < 1:
        raise ValueError(f"eval batch size must be >= 1, got {eval_batch_size}")
    if scale_name not in SCALES:
        raise ValueError(f"unknown scale {scale_name!r}; allowed: {', '.join(SCALES)}")
    scale = SCALES[scale_name]
    # Every scale field that can change a result is in each stage's configuration hash; how often a
    # training checkpoints cannot, so a run made before that field existed stays reusable.
    # The physics version too: a stage made on other physics (another MuJoCo, another constant) is refused,
    # never reused, so one run's tables never mix two physics.
    from lerobot_dextac.sim.physics_version import physics_version

    hashed = {k: v for k, v in asdict(scale).items()
              if k not in NOT_IN_HASH and not (k in HASHED_WHEN_SET and not v)}
    common = {"scale": hashed, "physics_version": physics_version()}
    return Plan(scale_name, scale, common, Path(out), workers, device, eval_batch_size)


@dataclass
class Ablation:
    """The stages of the paper's Experiment A that later suites build on: demonstrations per size, the one
    training dataset, the two networks, and the Tables I-II evals by (policy key, size)."""

    demos: list[Stage]
    dataset: Stage
    trains: dict[str, Stage]
    evals: dict[tuple[str, int], Stage]


def ablation_stages(plan: Plan) -> Ablation:
    """Every stage of Tables I-II (the evals over the trained sizes and the unseen 20 mL)."""
    demos = [demo_stage(plan, f"demos_{s}ml", s, demo_seeds(s, plan.scale.demos_per_size)) for s in TRAIN_SIZES_ML]
    dataset = dataset_stage(plan, "dataset", [[d] for d in demos])
    trains = {net: train_stage(plan, f"train_{net}", yaml, dataset) for net, yaml in NETWORK_CONFIGS.items()}
    evals = {}
    for policy in POLICIES:
        for size in eval_sizes("all"):
            seeds = eval_seeds(size, plan.scale.trials(size))
            evals[(policy.key, size)] = eval_stage(plan, f"eval_{policy.key}_{size}ml", policy, trains[policy.network],
                                                   size, seeds)
    return Ablation(demos, dataset, trains, evals)


def demo_stage(plan: Plan, name: str, size: int, seeds: list[int], start: str = "open") -> Stage:
    """Taught demonstrations of one size at ``seeds``, one dataset ``<stage>/dextac_<size>ml``."""
    scale = plan.scale
    cfg = {**plan.common, "size_ml": size, "seeds": seeds}
    if start != "open":  # the open start's configuration stays as it was before starts were a choice
        cfg["start"] = start

    def run_demos(d: Path, st: Stage):
        h, w = scale.image_hw
        cmd = [
            _bin("lerobot-dextac-demos"),
            f"--sizes=[{size}]",
            f"--dataset.num_episodes={len(seeds)}",
            f"--dataset.root={d / f'dextac_{size}ml'}",
            f"--seed={seeds[0]}",
            f"--image_hw=[{h},{w}]",
            f"--workers={plan.workers}",
        ]
        if start != "open":
            cmd += [f"--start={start}"]
        if scale.demo_max_frames is not None:
            cmd += [f"--max_frames={scale.demo_max_frames}"]
        st.sh(cmd, d / "log.txt")

    def check_demos(d: Path):
        info = _info(d / f"dextac_{size}ml")
        if info is None:
            return "no dataset"
        n = len(seeds)
        return "" if info.get("total_episodes") == n else f"{info.get('total_episodes')} episodes, {n} wanted"

    return Stage(name, cfg, run_demos, check_demos, seeds=seeds,
                 cost_s=len(seeds) * (8.0 if scale.demo_max_frames else 30.0) + 10.0)


def _demo_root(plan: Plan, st: Stage) -> Path:
    """The dataset a demo stage records."""
    return plan.out / st.name / f"dextac_{st.config['size_ml']}ml"


def dataset_stage(plan: Plan, name: str, groups: list[list[Stage]], per_group: int | None = None) -> Stage:
    """One training dataset: LeRobot's aggregate of the demo stages (``groups``: one list per syringe size, in
    order), then the paper's 0.5 degree filter. ``per_group``: keep only the first that many demonstrations of
    each group (the data-efficiency subsets; None: all)."""
    scale = plan.scale
    sources = [st for group in groups for st in group]
    cfg = {**plan.common, "inputs": [st.hash for st in sources], "threshold_deg": 0.5}
    if per_group is not None:
        cfg["episodes_per_size"] = per_group

    def run_dataset(d: Path, st: Stage):
        from lerobot_dextac.lerobot_compat import fast_episode_writes

        with fast_episode_writes():  # LeRobot's writer, the same files, without rereading every stats column
            _aggregate_and_filter(d, st)

    def _aggregate_and_filter(d: Path, st: Stage):
        from lerobot_dextac.datasets.sample_filter import filter_dataset
        from lerobot_dextac.lerobot_compat import aggregate_datasets  # LeRobot's, arrays kept (see there)

        roots = [_demo_root(plan, src) for src in sources]
        # concatenate_data=False: LeRobot 0.6.1 packs parquet shards with pandas.concat, which fails on our
        # (415, 3) marker arrays ("PandasArrayExtensionDtype has no attribute 'v'"); one parquet per source
        # file is the same dataset. Upstream fix: concatenate with pyarrow (pa.concat_tables) instead.
        aggregate_datasets(
            [f"local/{src.name}" for src in sources],
            "local/dextac_merged",
            roots=roots,
            aggr_root=d / "merged",
            concatenate_data=False,
        )
        keep = None
        if per_group is not None:  # the aggregate holds the sources' episodes in order: take each group's first
            keep, first = [], 0
            for group in groups:
                n = sum(_info(_demo_root(plan, src))["total_episodes"] for src in group)
                if n < per_group:
                    raise ValueError(f"{name}: {per_group} demonstrations per size wanted, {n} recorded")
                keep += list(range(first, first + per_group))
                first += n
        summary = filter_dataset(d / "merged", d / "train", 0.5, "local/dextac_merged", TRAIN_REPO_ID, episodes=keep)
        shutil.rmtree(d / "merged")  # the filtered copy is what trains; the sources stay in demos_*
        (d / "filter_summary.json").write_text(json.dumps(summary, indent=1, default=str))
        what = "" if keep is None else f", first {per_group} per size"
        st.record_command(["python", "-c", f"aggregate_datasets(...) + filter_dataset(..., 0.5 deg{what})"])

    want = (per_group if per_group is not None else scale.demos_per_size) * len(groups)

    def check_dataset(d: Path):
        info = _info(d / "train")
        if info is None:
            return "no training dataset"
        return "" if info.get("total_episodes") == want else f"{info.get('total_episodes')} episodes, {want} wanted"

    return Stage(name, cfg, run_dataset, check_dataset, cost_s=20.0 + 2.0 * want / len(groups))


TRAIN_SEED = 1000  # lerobot-train's --seed of the first network of each kind


def train_stage(plan: Plan, name: str, yaml: str, dataset: Stage, seed: int = TRAIN_SEED) -> Stage:
    """``lerobot-train`` of one policy config (``configs/policy/<yaml>``) on ``dataset``'s filtered copy."""
    scale = plan.scale
    cfg = {**plan.common, "input": dataset.hash, "config_file": yaml, "config_text": (_config_dir() / yaml).read_text()}
    if seed != TRAIN_SEED:  # the first seed's configuration stays as it was before seeds were a choice
        cfg["train_seed"] = seed

    def run_train(d: Path, st: Stage):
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
                f"--dataset.root={plan.out / dataset.name / 'train'}",
                f"--output_dir={d / 'train'}",
                f"--steps={scale.train_steps}",
                f"--batch_size={scale.batch_size}",
                f"--save_freq={scale.save_freq}",
                f"--log_freq={max(1, min(50, scale.train_steps))}",
                f"--policy.image_hw=[{scale.image_hw[0]},{scale.image_hw[1]}]",
                "--num_workers=0",
                "--wandb.enable=false",
                f"--seed={seed}",
                *scale.policy_overrides,
            ]
            if plan.device != "cpu":  # the configs' own device is cpu
                cmd += [f"--policy.device={plan.device}"]
        st.sh(cmd, d / "log.txt")

    def check_train(d: Path):
        final = checkpoint(plan, name)
        missing = [n for n in ("config.json", "model.safetensors") if not (final / n).is_file()]
        return f"final checkpoint {final.parent.name} lacks {missing}" if missing else ""

    return Stage(name, cfg, run_train, check_train, seeds=[seed], resumable=True,
                 cost_s=30.0 + scale.train_steps * scale.batch_size * 0.17)


def checkpoint(plan: Plan, train_name: str) -> Path:
    """The final checkpoint of a train stage (the one the evals load)."""
    return plan.out / train_name / "train" / "checkpoints" / f"{plan.scale.train_steps:06d}" / "pretrained_model"


def eval_stage(plan: Plan, name: str, policy: PolicyRun, train: Stage, size: int, seeds: list[int],
               env_args: dict | None = None) -> Stage:
    """``lerobot-eval`` of ``train``'s network on ``size`` mL at ``seeds`` with the policy's controller mode;
    ``env_args``: further ``--env.<key>=<value>`` fields (a start, a perturbation), part of the hash."""
    scale = plan.scale
    env_args = dict(env_args or {})
    cfg = {**plan.common, "input": train.hash, "policy": asdict(policy), "size_ml": size, "seeds": seeds}
    if env_args:  # the plain evals' configuration stays as it was before env fields were a choice
        cfg["env"] = env_args

    def run_eval(d: Path, st: Stage):
        from lerobot_dextac.envs.eval_merge import merge_eval_outputs
        from lerobot_dextac.seed_ranges import split_seeds

        base = [
            _bin("lerobot-eval"),
            f"--policy.path={checkpoint(plan, train.name)}",
            f"--policy.device={plan.device}",
            f"--policy.compile_inference={str(scale.compile_inference).lower()}",
            "--env.type=dextac_syringe",
            f"--env.syringe_ml={size}",
            f"--env.controller.mode={policy.controller}",
            f"--env.observation_height={scale.image_hw[0]}",
            f"--env.observation_width={scale.image_hw[1]}",
            f"--env.tactile_height={scale.image_hw[0]}",
            f"--env.tactile_width={scale.image_hw[1]}",
            f"--env.episode_length_s={scale.episode_length_s}",
            *(f"--env.{k}={v}" for k, v in env_args.items()),
            *([] if scale.render_hw is None else [f"--env.render_height={scale.render_hw[0]}",
                                                  f"--env.render_width={scale.render_hw[1]}"]),
        ]

        def part(seed: int, n: int, output_dir: Path) -> list[str]:
            return base + [
                f"--eval.n_episodes={n}",
                f"--eval.batch_size={min(plan.eval_batch_size or scale.eval_batch_size, n)}",
                f"--seed={seed}",
                f"--output_dir={output_dir}",
            ]

        ranges = split_seeds(seeds[0], len(seeds), plan.workers)
        if len(ranges) == 1:
            st.sh(part(seeds[0], len(seeds), d / "eval"), d / "log.txt")
            return
        dirs = [d / "parts" / f"seed{s}" for s, _ in ranges]
        st.sh_side_by_side(
            [part(s, n, o) for (s, n), o in zip(ranges, dirs, strict=False)],
            [d / f"log_seed{s}.txt" for s, _ in ranges],
        )
        merge_eval_outputs(dirs, d / "eval")
        st.record_command(["lerobot-dextac-merge-eval", f"--parts=[{','.join(map(str, dirs))}]",
                            f"--output_dir={d / 'eval'}"])

    def check_eval(d: Path):
        records = read_outcomes(d)
        got = sorted(r["seed"] for r in records)
        if not (d / "eval" / "eval_info.json").is_file():
            return "no eval_info.json"
        return "" if got[: len(seeds)] == seeds else f"outcome records for seeds {got}, {seeds} wanted"

    return Stage(name, cfg, run_eval, check_eval, seeds=seeds,
                 cost_s=15.0 + len(seeds) * scale.episode_length_s * 1.5)


def read_outcomes(stage_dir: Path) -> list[dict]:
    """The env's per-episode outcome records of one eval stage, in seed order (lerobot-eval may run surplus
    episodes in a last, partly used batch; those are the highest seeds)."""
    from lerobot_dextac.envs.eval_merge import outcome_records

    return outcome_records(stage_dir / "eval")
