"""lerobot-dextac-bench prints the policy ratios against stock ACT and the simulation step split
(tiny sizes: this checks the output, not the timings)."""

import json

import pytest


@pytest.mark.slow
def test_policy_bench_prints_both_ratios(tmp_path, capsys):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "bench.json"
    assert bench.main(["--policy", "--policy-batch-size", "2", "--policy-image-hw", "48", "64",
                       "--policy-dim-model", "64", "--policy-chunk-size", "10", "--policy-train-steps", "1",
                       "--policy-infer-iters", "1", "--policy-rounds", "1", "--json", str(out)]) == 0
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
    assert bench.main(["--sim", "--steps", "5", "--json", str(out)]) == 0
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
    assert bench.main(["--train-e2e", str(ds.root), "--train-repo-id", ds.repo_id, "--train-steps", "3",
                       "--train-batch-size", "2", "--train-num-workers", "0", "--json", str(out)]) == 0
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
    assert make_replay(["--syringe-ml", "30", "--seed", "0", "--out", str(ckpt)]) == 0
    out = tmp_path / "bench.json"
    assert bench.main(["--eval", str(ckpt), "--eval-batch-sizes", "1", "2", "--eval-episodes", "2",
                       "--json", str(out)]) == 0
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
                "--demos",
                "--demos-episodes",
                "2",
                "--demos-first-seed",
                "3",
                "--demos-max-frames",
                "6",
                "--json",
                str(out),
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
