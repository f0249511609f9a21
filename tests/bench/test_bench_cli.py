"""lerobot-dextac-bench prints the policy ratios against stock ACT and the simulation step split
(tiny sizes: this checks the output, not the timings); its draccus flags reach each section, and a bad
value exits with a message naming it."""

import json

import pytest

from lerobot_dextac.bench import cli_bench, demos_bench, launch_bench, policy_bench, sim_bench, storage_bench
from lerobot_dextac.bench.cli_bench import EvalBenchOptions, TrainE2EBenchOptions
from lerobot_dextac.bench.demos_bench import DemosBenchOptions
from lerobot_dextac.bench.launch_bench import LaunchBenchOptions
from lerobot_dextac.bench.policy_bench import PolicyBenchOptions
from lerobot_dextac.bench.storage_bench import StorageBenchOptions


@pytest.fixture
def sections(monkeypatch):
    """Every section's run function replaced by one that records its arguments: {section: [args, ...]}."""
    import lerobot_dextac.controller.bench as controller_bench
    import lerobot_dextac.tactile.bench as tactile_bench

    calls: dict[str, list] = {}

    def fake(name):
        def run(*args, **kwargs):
            calls.setdefault(name, []).append((args, kwargs))
            return {f"{name}.ran": 1.0}

        return run

    for module, func, name in (
        (sim_bench, "run_sim_bench", "sim"),
        (controller_bench, "run_controller_bench", "controller"),
        (tactile_bench, "run_stereo_bench", "stereo"),
        (policy_bench, "run_policy_bench", "policy"),
        (cli_bench, "run_train_e2e_bench", "train_e2e"),
        (cli_bench, "run_eval_bench", "eval"),
        (storage_bench, "run_storage_bench", "storage"),
        (demos_bench, "run_demos_bench", "demos"),
        (launch_bench, "run_launch_bench", "launch"),
    ):
        monkeypatch.setattr(module, func, fake(name))
    return calls


def test_no_section_runs_sim_controller_and_stereo(sections, tmp_path):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "bench.json"
    assert bench.main([f"--json={out}"]) == 0
    assert set(sections) == {"sim", "controller", "stereo"}
    assert [kw["n_steps"] for _, kw in sections["sim"]] == [150, 150]  # default and paper resolution
    assert json.loads(out.read_text()) == {"sim.ran": 1.0, "controller.ran": 1.0, "stereo.ran": 1.0}


def test_flags_reach_each_section_as_its_options(sections, tmp_path):
    from lerobot_dextac.scripts import bench

    (tmp_path / "ds").mkdir()
    argv = [
        "--sim=true", "--sim_options.steps=5",
        "--policy=true", "--policy_options.batch_size=2", "--policy_options.image_hw=[48,64]",
        f"--train_e2e={tmp_path / 'ds'}", "--train_e2e_options.repo_id=local/x",
        "--train_e2e_options.num_workers=[0]",
        "--eval=ckpt", "--eval_options.batch_sizes=[1,2]", "--eval_options.processes=[]",
        "--storage=true", "--storage_options.settings=[av1_crf30_g10]", "--storage_options.train_steps=0",
        "--demos=true", "--demos_options.num_episodes=2", "--demos_options.max_frames=6",
        "--launch=true", "--launch_options.runs=2",
    ]
    assert bench.main(argv) == 0
    assert set(sections) == {"sim", "policy", "train_e2e", "eval", "storage", "demos", "launch"}  # no defaults
    assert [kw["n_steps"] for _, kw in sections["sim"]] == [5, 5]
    args = {name: sections[name][0][0] for name in ("policy", "train_e2e", "eval", "storage", "demos", "launch")}
    assert args["policy"] == (PolicyBenchOptions(batch_size=2, image_hw=(48, 64)),)
    root, train = args["train_e2e"]
    assert str(root) == str(tmp_path / "ds") and train == TrainE2EBenchOptions(repo_id="local/x", num_workers=[0])
    ckpt, ev = args["eval"]
    assert str(ckpt) == "ckpt" and ev == EvalBenchOptions(batch_sizes=[1, 2], processes=[])
    assert args["storage"] == (StorageBenchOptions(settings=["av1_crf30_g10"], train_steps=0),)
    assert args["demos"] == (DemosBenchOptions(num_episodes=2, max_frames=6),)
    assert args["launch"] == (LaunchBenchOptions(runs=2),)


@pytest.mark.parametrize(
    ("flag", "named"),
    [
        ("--storage_options.settings=[av1_crf30_g10,vp9_crf30]", ["vp9_crf30", "av1_crf30_g10", "lerobot_default"]),
        ("--storage_options.settings=[]", ["--storage_options.settings", "lerobot_default"]),
        ("--policy_options.batch_size=0", ["--policy_options.batch_size", ">= 1", "0"]),
        ("--policy_options.image_hw=[0,64]", ["--policy_options.image_hw", "[0, 64]"]),
        ("--train_e2e_options.num_workers=[0,-1]", ["--train_e2e_options.num_workers", "[0, -1]"]),
        ("--eval_options.batch_sizes=[]", ["--eval_options.batch_sizes", "[]"]),
        ("--eval_options.syringe_ml=25", ["--eval_options.syringe_ml", "25", "[20, 30, 50, 60]"]),
        ("--demos_options.max_frames=0", ["--demos_options.max_frames", "0"]),
        ("--sim_options.steps=-3", ["--sim_options.steps", "-3"]),
        ("--eval_options.episode_length_s=0", ["--eval_options.episode_length_s", "0"]),
        ("--launch_options.runs=0", ["--launch_options.runs", "0"]),
        ("--train_e2e=/no/such/dataset", ["--train_e2e", "/no/such/dataset"]),
    ],
)
def test_a_bad_value_exits_naming_it(sections, flag, named):
    from lerobot_dextac.scripts import bench

    with pytest.raises(SystemExit) as err:
        bench.main([flag])
    message = str(err.value.code)
    assert message.startswith("lerobot-dextac-bench: ")
    for part in named:
        assert part in message
    assert not sections  # nothing ran


def test_train_e2e_and_eval_options_become_lerobot_flags(monkeypatch, tmp_path):
    """The options' values reach lerobot-train's and lerobot-eval's command lines (no run: the log is faked)."""
    import subprocess

    commands = []

    def run(cmd, **kwargs):
        commands.append(cmd)
        log = "".join(f"step:{s} smpl:2 updt_s:0.400 data_s:0.100\n" for s in range(1, 4))
        return subprocess.CompletedProcess(cmd, 0, stdout=log, stderr="")

    monkeypatch.setattr(cli_bench.subprocess, "run", run)
    res = cli_bench.run_train_e2e_bench(tmp_path, TrainE2EBenchOptions(repo_id="local/x", steps=3, batch_size=2,
                                                                       num_workers=[0, 1]))
    assert len(commands) == 4  # stock act and dextac_act per worker count
    for cmd, workers in zip(commands, (0, 0, 1, 1), strict=True):
        assert {"--dataset.repo_id=local/x", f"--dataset.root={tmp_path}", "--batch_size=2", "--steps=3",
                f"--num_workers={workers}"} <= set(cmd)
    assert res["train_e2e.workers1.dextac_act.samples_per_s"] == pytest.approx(2 / 0.5)
    cmd = cli_bench._eval_cmd(tmp_path / "ckpt", EvalBenchOptions(num_episodes=4, syringe_ml=50), 2, True,
                              tmp_path / "out")
    assert {f"--policy.path={tmp_path / 'ckpt'}", "--env.syringe_ml=50", "--eval.n_episodes=4",
            "--eval.batch_size=2", "--eval.use_async_envs=true", "--seed=1000"} <= set(cmd)
    assert not any(a.startswith("--env.episode_length_s") for a in cmd)  # the env's own 15 s
    cmd = cli_bench._eval_cmd(tmp_path / "ckpt", EvalBenchOptions(episode_length_s=2.5), 1, False, tmp_path / "out")
    assert "--env.episode_length_s=2.5" in cmd


@pytest.mark.slow
def test_policy_bench_prints_both_ratios(tmp_path, capsys):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "bench.json"
    assert bench.main(["--policy=true", "--policy_options.batch_size=2", "--policy_options.image_hw=[48,64]",
                       "--policy_options.dim_model=64", "--policy_options.chunk_size=10",
                       "--policy_options.train_steps=1", "--policy_options.infer_iters=1",
                       "--policy_options.rounds=1", f"--json={out}"]) == 0
    printed = capsys.readouterr().out
    results = json.loads(out.read_text())
    for key in ("policy.train_speedup_vs_act", "policy.chunk_speedup_vs_act"):
        assert key in printed and results[key] > 0
    # The ceiling: a tiny network runs far below the big matrix product's rate, never above it.
    assert results["policy.network_train_gflop_per_step"] > results["policy.network_chunk_gflop"] > 0
    for part in ("train", "chunk"):
        assert 0 < results[f"policy.dextac_act.{part}_fraction_of_ceiling"] < 1
    assert results["policy.train_speedup_vs_act_ceiling"] > results["policy.train_speedup_vs_act"]
    assert isinstance(results["policy.target_chunk_20ms_reachable"], bool)


def test_sim_bench_splits_the_control_step(tmp_path):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "bench.json"
    assert bench.main(["--sim=true", "--sim_options.steps=5", f"--json={out}"]) == 0
    res = json.loads(out.read_text())
    for part in ("physics", "gel", "fixed_render", "tactile_images", "step_total"):
        assert res[f"sim_96x128_{part}_ms"] > 0
    assert res["sim_480x640_real_time_factor"] > 0


@pytest.mark.slow
def test_train_e2e_bench_runs_both_policies_through_lerobot_train(tmp_path):
    from lerobot_dextac.policies.dextac_act.synthetic import make_synthetic_dextac_dataset
    from lerobot_dextac.scripts import bench

    ds = make_synthetic_dextac_dataset(tmp_path / "ds", image_hw=(96, 128), n_episodes=1)
    out = tmp_path / "bench.json"
    assert bench.main([f"--train_e2e={ds.root}", f"--train_e2e_options.repo_id={ds.repo_id}",
                       "--train_e2e_options.steps=3", "--train_e2e_options.batch_size=2",
                       "--train_e2e_options.num_workers=[0]", f"--json={out}"]) == 0
    res = json.loads(out.read_text())
    for policy in ("act", "dextac_act"):
        assert res[f"train_e2e.workers0.{policy}.samples_per_s"] > 0
        assert res[f"train_e2e.workers0.{policy}.data_s"] >= 0
    assert res["train_e2e.workers0.speedup_vs_act"] > 0


@pytest.mark.slow
def test_eval_bench_times_lerobot_eval_per_batch_size(tmp_path):
    from lerobot_dextac.scripts import bench
    from lerobot_dextac.scripts.make_replay_policy import main as make_replay

    ckpt = tmp_path / "ckpt"
    assert make_replay(["--syringe_ml=30", "--seed=0", f"--out={ckpt}"]) == 0
    out = tmp_path / "bench.json"
    assert bench.main([f"--eval={ckpt}", "--eval_options.batch_sizes=[1,2]", "--eval_options.num_episodes=2",
                       "--eval_options.episode_length_s=2", f"--json={out}"]) == 0
    res = json.loads(out.read_text())
    for name in ("eval.batch1.sync", "eval.batch2.sync", "eval.batch2.async"):
        assert res[f"{name}.trials_per_min"] > 0
    assert "eval.batch1.async" not in res  # LeRobot runs batch 1 in a sync env anyway
    # The two seeds as two side-by-side processes, merged: each seed's outcome as in one process.
    assert res["eval.processes2.batch1.trials_per_min"] > 0
    assert res["eval.processes2.batch1.same_outcomes_as_one_process"] is True
    assert res["eval.fastest"] in (
        "eval.batch1.sync",
        "eval.batch2.sync",
        "eval.batch2.async",
        "eval.processes2.batch1",
    )


@pytest.mark.slow
def test_demos_bench_records_the_same_demonstrations_per_setting(tmp_path):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "demos.json"
    assert (
        bench.main(
            [
                "--demos=true",
                "--demos_options.num_episodes=2",
                "--demos_options.first_seed=3",
                "--demos_options.max_frames=6",
                f"--json={out}",
            ]
        )
        == 0
    )
    res = json.loads(out.read_text())
    assert res["demos.frames"] == 12  # every setting recorded the same 2 x 6 frames (checked by the bench)
    for name in ("simulation_only", "video", "video_lerobot_defaults", "png", "png_lerobot_defaults"):
        assert res[f"demos.{name}.real_time_factor"] > 0
        # The work bound: no wall clock beats the CPU time spread over every core.
        all_cores = res["demos.cores"] * res["demos.simulated_s"] / res[f"demos.{name}.cpu_s"]
        assert res[f"demos.{name}.real_time_factor"] <= all_cores * 1.01
        assert res[f"demos.{name}.ceiling_real_time_factor"] == pytest.approx(
            min(all_cores, res["demos.simulation_only.real_time_factor"]), rel=0.02
        )
        assert res[f"demos.{name}.cpu_ms_per_frame"] > 0
    assert {
        "demos.video.speedup_vs_lerobot_defaults",
        "demos.png.target_5x_met",
        "demos.video.target_5x_reachable",
    } <= set(res)


@pytest.mark.timeout(300)
def test_launch_bench_starts_lerobot_eval_both_ways(tmp_path):
    out = launch_bench.run_launch_bench(LaunchBenchOptions(runs=1))
    assert set(out) == {"launch.subprocess_s", "launch.forkserver_s", "launch.forkserver_first_start_s",
                        "launch.forkserver_speedup"}
    assert out["launch.forkserver_speedup"] == out["launch.subprocess_s"] / out["launch.forkserver_s"]
