"""An episode's outcome depends on its seed, never on its place in a run: a small trained dextac_act
under the real lerobot-eval (4 episodes, 2 per batch) gives, per seed, the outcome record (first action
included) of that seed evaluated alone, in every controller mode; two consecutive
lerobot-dextac-rollout episodes likewise. And the same lerobot-eval run twice is bit-identical on CPU.

The episodes are 2 s (60 control steps, not a multiple of the 8-action chunks), so a per-tick anchor
that outlives its episode is caught on the second batch's very first action."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from dextac_policy_helpers import IMAGE_HW

pytestmark = pytest.mark.slow

EPISODE_S = 2.0


# A batch of 2 runs the network's kernels on other shapes than a batch of 1: bf16 inference then differs
# by ~1e-3 (measured: <= 9e-4 on F/CoP, 2e-5 rad on joints). A stale anchor moves the first action by the
# joint travel of a whole episode (tenths of a radian), far above these tolerances.
ACTION_ATOL = 0.01  # rad, N, mm
VALUE_ATOL = 0.02  # mean force (N) and CoP (mm) errors, plunger fraction, slip (mm), time (s)


WALL_CLOCK_KEYS = {"wall_s", "worst_step_ms", "overruns"}  # how long a step took, not what happened
# Per-step thumb trace (N, mm): the batch's bf16 differences compound over a closed-loop episode (measured:
# up to 0.13 mm of x_p over 2 s); a stale anchor moves the commands by tens of mm.
TRACE_ATOL = 0.5


def assert_same_episode(got: dict, want: dict, what: str) -> None:
    assert got.keys() == want.keys(), what
    for key, value in want.items():
        if key in WALL_CLOCK_KEYS:
            continue
        if key == "thumb_trace":
            for name, series in value.items():
                a = np.array(got[key][name], dtype=float)  # None (no reading) -> nan
                b = np.array(series, dtype=float)
                assert a.shape == b.shape, f"{what}: thumb_trace.{name} has {a.shape} steps, alone {b.shape}"
                np.testing.assert_allclose(a, b, atol=TRACE_ATOL, rtol=0, equal_nan=True,
                                           err_msg=f"{what}: thumb_trace.{name}")
        elif key == "first_action":
            torch.testing.assert_close(torch.tensor(got[key]), torch.tensor(value), atol=ACTION_ATOL, rtol=0,
                                       msg=lambda m: f"{what}: first action differs: {m}")
        elif isinstance(value, float):
            assert got[key] == pytest.approx(value, abs=VALUE_ATOL), f"{what}: {key} {got[key]} vs {value}"
        elif isinstance(value, dict) and all(isinstance(v, float) for v in value.values()):
            assert got[key] == pytest.approx(value, abs=VALUE_ATOL), f"{what}: {key} {got[key]} vs {value}"
        else:
            assert got[key] == value, f"{what}: {key} {got[key]!r} vs {value!r}"


@pytest.fixture(scope="module")
def checkpoint(tmp_path_factory):
    """A tiny dextac_act trained for 20 steps on a synthetic dataset, saved as lerobot-train saves it."""
    from dextac_policy_helpers import save_tiny_checkpoint

    return save_tiny_checkpoint(tmp_path_factory.mktemp("independence"), train_steps=20)


def _eval(checkpoint: Path, out: Path, mode: str, first_seed: int, n_episodes: int, batch_size: int) -> dict:
    """The real lerobot-eval (its CLI entry point, in this process), with async vector envs as by default."""
    from lerobot.scripts import lerobot_eval

    argv = ["lerobot-eval", f"--policy.path={checkpoint}", "--policy.device=cpu", "--env.type=dextac_syringe",
            "--env.syringe_ml=30", f"--env.controller.mode={mode}", f"--env.episode_length_s={EPISODE_S}",
            f"--env.observation_height={IMAGE_HW[0]}", f"--env.observation_width={IMAGE_HW[1]}",
            f"--env.tactile_height={IMAGE_HW[0]}", f"--env.tactile_width={IMAGE_HW[1]}",
            f"--eval.n_episodes={n_episodes}", f"--eval.batch_size={batch_size}", f"--seed={first_seed}",
            f"--output_dir={out}"]
    old = sys.argv
    sys.argv = argv
    try:
        lerobot_eval.eval_main()
    finally:
        sys.argv = old
    records = [json.loads(x) for f in (out / "dextac_outcomes").glob("*.jsonl") for x in f.read_text().splitlines()]
    by_seed = {r["seed"]: r for r in records}
    assert len(by_seed) == len(records) == n_episodes, records  # one record per episode, every episode
    return by_seed


@pytest.mark.parametrize("mode", ["position", "force", "force_cop"])
def test_lerobot_eval_outcome_per_seed_equals_that_seed_alone(checkpoint, tmp_path, mode):
    together = _eval(checkpoint, tmp_path / "together", mode, first_seed=1000, n_episodes=4, batch_size=2)
    assert sorted(together) == [1000, 1001, 1002, 1003]
    for seed, record in together.items():
        assert record["n_steps"] <= EPISODE_S * 30 and record["first_action"] is not None
        alone = _eval(checkpoint, tmp_path / f"alone_{seed}", mode, first_seed=seed, n_episodes=1, batch_size=1)
        assert_same_episode(record, alone[seed], f"seed {seed} ({mode})")


def test_lerobot_eval_is_bit_identical_when_repeated(checkpoint, tmp_path):
    """Same checkpoint, seeds and batch shape: every recorded value equal, not just close."""
    first = _eval(checkpoint, tmp_path / "a", "force_cop", first_seed=1000, n_episodes=2, batch_size=2)
    again = _eval(checkpoint, tmp_path / "b", "force_cop", first_seed=1000, n_episodes=2, batch_size=2)
    for seed, record in first.items():
        assert {k: v for k, v in again[seed].items() if k not in WALL_CLOCK_KEYS} == \
            {k: v for k, v in record.items() if k not in WALL_CLOCK_KEYS}, f"seed {seed}"


def _rollout(checkpoint: Path, tmp_path: Path, name: str, seed: int, episodes: int) -> tuple[list[dict], list]:
    out_json = tmp_path / f"{name}.json"
    cmd = [
        sys.executable,
        "-m",
        "lerobot_dextac.scripts.rollout",
        "--robot.type=gex_dextac",
        "--robot.mode=deployment",
        "--robot.controller.mode=force_cop",
        f"--robot.seed={seed}",
        f"--robot.fixed_camera_hw=[{IMAGE_HW[0]},{IMAGE_HW[1]}]",
        f"--robot.tactile_hw=[{IMAGE_HW[0]},{IMAGE_HW[1]}]",
        f"--policy.path={checkpoint}",
        f"--episodes={episodes}",
        f"--episode_time_s={EPISODE_S}",
        f"--dataset.root={tmp_path / name}",
        f"--output_json={out_json}",
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, timeout=600, env={**os.environ, "MUJOCO_GL": "egl"})
    assert run.returncode == 0, run.stderr[-3000:]
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    ds = LeRobotDataset("local/dextac_rollout", root=tmp_path / name)
    first_actions = [ds[int(ds.meta.episodes["dataset_from_index"][e])]["action"] for e in range(episodes)]
    return json.loads(out_json.read_text()), first_actions


def test_two_rollout_episodes_equal_each_seed_alone(checkpoint, tmp_path):
    both, both_first = _rollout(checkpoint, tmp_path, "both", seed=1000, episodes=2)
    alone, alone_first = _rollout(checkpoint, tmp_path, "alone", seed=1001, episodes=1)
    assert [r["seed"] for r in both] == [1000, 1001] and alone[0]["seed"] == 1001
    assert_same_episode({**both[1], "episode": 0}, alone[0], "rollout seed 1001")
    torch.testing.assert_close(both_first[1], alone_first[0], atol=ACTION_ATOL, rtol=0)
