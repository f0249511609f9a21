"""The 0.1.0 argparse flags of each ``lerobot-dextac-*`` tool where they differ from its draccus flags by more
than hyphens, kept for this release with a deprecation message (``_legacy_cli``). Delete this table, its use in
``_args.parse_cli`` and ``_legacy_cli`` in 0.2.0. A tool absent here (``-demos``, ``-filter``, ``-rollout``)
took draccus flags already."""

from __future__ import annotations

from pathlib import Path

from lerobot_dextac.scripts._legacy_cli import BOOL_WORDS, LegacyFlags


def _viz_save(value: str) -> tuple[str, ...]:
    """0.1.0's ``--save FILE.rrd``: now ``--save=true`` into ``--output_dir`` (as lerobot-dataset-viz), the
    file named ``<repo_id>_episode_<K>.rrd`` there."""
    if value in BOOL_WORDS:
        return (f"--save={value}",)
    return ("--save=true", f"--output_dir={Path(value).parent}")


# Old flag of lerobot-dextac-bench -> its field, grouped per option block as in 0.1.0.
_BENCH_RENAMED = {
    "--steps": "sim_options.steps",
    **{f"--policy-{old}": f"policy_options.{new}" for old, new in (
        ("batch-size", "batch_size"), ("image-hw", "image_hw"), ("dim-model", "dim_model"),
        ("chunk-size", "chunk_size"), ("train-steps", "train_steps"), ("infer-iters", "infer_iters"),
        ("rounds", "rounds"))},
    **{f"--train-{old}": f"train_e2e_options.{new}" for old, new in (
        ("repo-id", "repo_id"), ("steps", "steps"), ("batch-size", "batch_size"), ("num-workers", "num_workers"))},
    **{f"--eval-{old}": f"eval_options.{new}" for old, new in (
        ("batch-sizes", "batch_sizes"), ("episodes", "num_episodes"), ("syringe-ml", "syringe_ml"),
        ("processes", "processes"))},
    **{f"--storage-{old}": f"storage_options.{new}" for old, new in (
        ("demos", "num_episodes"), ("first-seed", "first_seed"), ("settings", "settings"),
        ("train-steps", "train_steps"), ("keep", "keep_dir"))},
    **{f"--demos-{old}": f"demos_options.{new}" for old, new in (
        ("episodes", "num_episodes"), ("first-seed", "first_seed"), ("max-frames", "max_frames"))},
}

NO_CHECK = {"--no-check": ("--check=false",)}

LEGACY_FLAGS: dict[str, LegacyFlags] = {
    "lerobot-dextac-add-markers": LegacyFlags(positional=("root",), switches=NO_CHECK),
    "lerobot-dextac-bench": LegacyFlags(renamed=_BENCH_RENAMED),
    "lerobot-dextac-calibrate-biotip": LegacyFlags(),
    "lerobot-dextac-check": LegacyFlags(),
    "lerobot-dextac-estimate-stiffness": LegacyFlags(),
    "lerobot-dextac-experiments": LegacyFlags(),
    "lerobot-dextac-merge-eval": LegacyFlags(positional=("parts",)),
    "lerobot-dextac-repair": LegacyFlags(positional=("root",), switches=NO_CHECK),
    "lerobot-dextac-replay-policy": LegacyFlags(),
    "lerobot-dextac-report": LegacyFlags(positional=("eval_dirs",)),
    "lerobot-dextac-viz": LegacyFlags(renamed={"--episode": "episode_index"}, switches={"--web": ("--mode=distant",)},
                                      converted={"--save": _viz_save}),
}
