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


def test_sim_bench_splits_the_control_step(tmp_path):
    from lerobot_dextac.scripts import bench

    out = tmp_path / "bench.json"
    assert bench.main(["--sim", "--steps", "5", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    for part in ("physics", "gel", "fixed_render", "tactile_images", "step_total"):
        assert res[f"sim_96x128_{part}_ms"] > 0
    assert res["sim_480x640_real_time_factor"] > 0
