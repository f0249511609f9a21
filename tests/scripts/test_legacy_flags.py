"""The 0.1.0 argparse flags of the ``lerobot-dextac-*`` tools still work this release: each old command line
parses to the same config as its draccus form, with one deprecation message on stderr naming every old flag
and its replacement; draccus flags alone print nothing, and the two forms mix. Parsing only, except one
report run end to end."""

from __future__ import annotations

import shlex

import pytest

from lerobot_dextac.scripts import (
    add_markers,
    bench,
    calibrate_biotip,
    check,
    estimate_stiffness,
    experiments,
    make_replay_policy,
    merge_eval,
    repair,
    report,
    viz,
)
from lerobot_dextac.scripts._args import parse_cli
from lerobot_dextac.scripts._legacy_cli import field_types
from lerobot_dextac.scripts._legacy_flags import LEGACY_FLAGS

# (config, prog, 0.1.0 command line, the same in draccus flags, (old, new) pairs the message must name)
CASES = [
    (check.CheckConfig, "lerobot-dextac-check",
     "--sizes 30 50 --first-seed 1000 --seeds 3 --ideal-sensing --sweep rest_friction=0.4,0.8",
     "--sizes=[30,50] --first_seed=1000 --seeds=3 --ideal_sensing=true --sweep=rest_friction=0.4,0.8",
     [("--sizes 30 50", "--sizes=[30,50]"), ("--first-seed 1000", "--first_seed=1000"),
      ("--ideal-sensing", "--ideal_sensing=true")]),
    (estimate_stiffness.EstimateStiffnessConfig, "lerobot-dextac-estimate-stiffness",
     "--sizes 30 --first-seed 7 --workers 1", "--sizes=[30] --first_seed=7 --workers=1",
     [("--sizes 30", "--sizes=[30]")]),
    (report.ReportConfig, "lerobot-dextac-report",
     "runs/a runs/b --labels 'w/o CoP' DexTac --reasons --json t.json",
     "--eval_dirs=[runs/a,runs/b] '--labels=[w/o CoP,DexTac]' --reasons=true --json=t.json",
     [("runs/a runs/b", '--eval_dirs=["runs/a", "runs/b"]'), ("--reasons", "--reasons=true")]),
    (merge_eval.MergeEvalConfig, "lerobot-dextac-merge-eval", "p0 p1 --output_dir out",
     "--parts=[p0,p1] --output_dir=out", [("p0 p1", '--parts=["p0", "p1"]')]),
    (repair.RepairConfig, "lerobot-dextac-repair", "data/x --repo-id local/x --no-check",
     "--root=data/x --repo_id=local/x --check=false",
     [("data/x", "--root=data/x"), ("--repo-id local/x", "--repo_id=local/x"), ("--no-check", "--check=false")]),
    (add_markers.AddMarkersConfig, "lerobot-dextac-add-markers", "data/x --logs a.jsonl b.jsonl",
     "--root=data/x --logs=[a.jsonl,b.jsonl]", [("--logs a.jsonl b.jsonl", '--logs=["a.jsonl", "b.jsonl"]')]),
    (viz.VizConfig, "lerobot-dextac-viz", "--root data/x --episode 3 --web --web-port 9000",
     "--root=data/x --episode_index=3 --mode=distant --web_port=9000",
     [("--episode 3", "--episode_index=3"), ("--web", "--mode=distant"), ("--web-port 9000", "--web_port=9000")]),
    (viz.VizConfig, "lerobot-dextac-viz", "--root data/x --save out/ep.rrd",
     "--root=data/x --save=true --output_dir=out", [("--save out/ep.rrd", "--save=true --output_dir=out")]),
    (bench.BenchConfig, "lerobot-dextac-bench",
     "--sim --steps 20 --policy --policy-image-hw 48 64 --train-repo-id local/y --train-num-workers 0 "
     "--eval ckpt --eval-episodes 4 --eval-processes 1 2 --storage-keep kept --demos-max-frames 90",
     "--sim=true --sim_options.steps=20 --policy=true --policy_options.image_hw=[48,64] "
     "--train_e2e_options.repo_id=local/y --train_e2e_options.num_workers=[0] --eval=ckpt "
     "--eval_options.num_episodes=4 --eval_options.processes=[1,2] --storage_options.keep_dir=kept "
     "--demos_options.max_frames=90",
     [("--steps 20", "--sim_options.steps=20"), ("--policy-image-hw 48 64", "--policy_options.image_hw=[48,64]"),
      ("--eval-episodes 4", "--eval_options.num_episodes=4")]),
    (experiments.ExperimentsConfig, "lerobot-dextac-experiments",
     "--suite ablation --scale smoke --out runs/x --eval-batch-size 2 --report-only",
     "--suite=ablation --scale=smoke --out=runs/x --eval_batch_size=2 --report_only=true",
     [("--report-only", "--report_only=true")]),
    (calibrate_biotip.CalibrateBiotipConfig, "lerobot-dextac-calibrate-biotip",
     "--sensor-id biotip-thumb --side-by-side /dev/video2 --square-mm 2 --pattern 9x6",
     "--sensor_id=biotip-thumb --side_by_side=/dev/video2 --square_mm=2 --pattern=9x6",
     [("--side-by-side /dev/video2", "--side_by_side=/dev/video2")]),
    (make_replay_policy.ReplayPolicyConfig, "lerobot-dextac-replay-policy", "--syringe-ml 50 --seed 3 --out ck",
     "--syringe_ml=50 --seed=3 --out=ck", [("--syringe-ml 50", "--syringe_ml=50")]),
]


@pytest.mark.parametrize("config_cls, prog, old, new, named", CASES, ids=[f"{c[1]}:{c[2][:20]}" for c in CASES])
def test_old_flags_parse_as_their_draccus_form_with_one_message(config_cls, prog, old, new, named, capsys):
    expected = parse_cli(config_cls, shlex.split(new), prog)
    assert capsys.readouterr().err == ""  # draccus flags alone: no message
    assert parse_cli(config_cls, shlex.split(old), prog) == expected
    err = capsys.readouterr().err
    assert err.startswith(f"{prog}: the 0.1.0 argparse flags are deprecated and go in 0.2.0")
    for old_flag, new_flag in named:
        assert f"  {old_flag}  ->  {new_flag}" in err.splitlines(), err


def test_every_argparse_tool_has_its_table():
    """The 11 tools that took argparse flags in 0.1.0 (the other three took draccus already), each covered
    above, and every renamed or positional target a field of its tool (no dead entries)."""
    configs = {prog: config_cls for config_cls, prog, *_ in CASES}
    assert set(LEGACY_FLAGS) == set(configs) and len(configs) == 11
    for prog, legacy in LEGACY_FLAGS.items():
        fields = field_types(configs[prog])
        assert set(legacy.renamed.values()) | set(legacy.positional) <= set(fields), prog


def test_old_and_new_forms_mix_and_bad_values_are_still_refused(capsys):
    cfg = parse_cli(check.CheckConfig, ["--first-seed", "1000", "--sizes=[60]", "--exact_stiffness=true"],
                    "lerobot-dextac-check")
    assert (cfg.first_seed, cfg.sizes, cfg.exact_stiffness) == (1000, [60], True)
    assert "--first-seed 1000  ->  --first_seed=1000" in capsys.readouterr().err
    # A bool switch followed by a bool word is the draccus form; followed by anything else, argparse's.
    assert parse_cli(report.ReportConfig, ["--reasons", "false", "a"], "lerobot-dextac-report").reasons is False
    with pytest.raises(SystemExit, match=r"\[45\] in --sizes; allowed: \[20, 30, 50, 60\]"):
        check.main(["--sizes", "30", "45"])
    capsys.readouterr()
    with pytest.raises(SystemExit):  # a positional no field takes
        parse_cli(repair.RepairConfig, ["data/x", "extra"], "lerobot-dextac-repair")
    assert "unrecognized arguments: extra" in capsys.readouterr().err


def test_old_report_command_line_runs(tmp_path, capsys):
    from test_report import _write_run

    a = _write_run(tmp_path / "a", "force", {30: ["success", "failure"]})
    b = _write_run(tmp_path / "b", "force_cop", {30: ["success"]})
    assert report.main([str(a), str(b), "--labels", "w/o CoP", "DexTac", "--reasons"]) == 0
    out, err = capsys.readouterr()
    assert out.splitlines()[1].startswith("w/o CoP ") and out.splitlines()[2].startswith("DexTac ")
    assert "because failure" in out and "--reasons  ->  --reasons=true" in err
