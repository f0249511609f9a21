"""The draccus flags of lerobot-dextac-check, -estimate-stiffness, -replay-policy and -experiments: each parses
LeRobot-style flags (``--first_seed=1000``, ``--sizes='[30,60]'``, ``--report_only=true``) into its config, and a
bad value exits with a message naming the value and what is allowed. Parsing only: nothing is simulated."""

from __future__ import annotations

import pytest

from lerobot_dextac.scripts._args import parse_cli


def _refused(main, argv: list[str]) -> str:
    """The message ``main(argv)`` exits with."""
    with pytest.raises(SystemExit) as exc:
        main(argv)
    assert isinstance(exc.value.code, str), exc.value.code
    return exc.value.code


def test_check_flags():
    from lerobot_dextac.scripts import check

    cfg = parse_cli(check.CheckConfig, [], "lerobot-dextac-check")
    assert (cfg.sizes, cfg.seeds, cfg.first_seed, cfg.sweep) == ([20, 30, 50, 60], 20, 0, None)
    assert not cfg.ideal_sensing and not cfg.exact_stiffness and cfg.json is None
    cfg = parse_cli(
        check.CheckConfig,
        ["--first_seed=1000", "--seeds=10", "--sizes=[30,60]", "--sweep=offset_lateral_mm=-10,0,10",
         "--exact_stiffness=true", "--workers=1", "--json=check.json"],
        "lerobot-dextac-check",
    )
    assert (cfg.first_seed, cfg.seeds, cfg.sizes, cfg.workers, cfg.json) == (1000, 10, [30, 60], 1, "check.json")
    assert cfg.exact_stiffness and check.parse_sweep(cfg.sweep) == ("offset_lateral_mm", [-10.0, 0.0, 10.0])
    assert parse_cli(check.CheckConfig, ["--ideal_sensing=true", "--sweep=rest_friction=0.4"], "p").ideal_sensing

    msg = _refused(check.main, ["--seeds=0"])
    assert msg.startswith("lerobot-dextac-check: ") and "--seeds must be in [1, 10000], got 0" in msg
    assert "--first_seed must be in [0, " in _refused(check.main, ["--first_seed=-1"])
    assert "got 2147483000" in _refused(check.main, ["--first_seed=2147483000"])
    assert "[25] in --sizes; allowed: [20, 30, 50, 60]" in _refused(check.main, ["--sizes=[30,25]"])
    assert "'stiction' in --sweep; allowed: rest_friction" in _refused(check.main, ["--sweep=stiction=1"])
    msg = _refused(check.main, ["--ideal_sensing=true", "--sweep=marker_dropout=0,0.2"])
    assert "--sweep=marker_dropout=0,0.2 varies the marker tracking that --ideal_sensing=true turns off" in msg
    assert "`seeds`: Couldn't parse 'many'" in _refused(check.main, ["--seeds=many"])


def test_estimate_stiffness_flags():
    from lerobot_dextac.scripts import estimate_stiffness

    prog = "lerobot-dextac-estimate-stiffness"
    cfg = parse_cli(estimate_stiffness.EstimateStiffnessConfig, [], prog)
    assert (cfg.sizes, cfg.seeds, cfg.first_seed, cfg.json) == ([20, 30, 50, 60], 10, 0, None)
    cfg = parse_cli(estimate_stiffness.EstimateStiffnessConfig,
                    ["--sizes=[30]", "--seeds=1", "--first_seed=1", "--workers=1", "--json=k.json"], prog)
    assert (cfg.sizes, cfg.seeds, cfg.first_seed, cfg.workers, cfg.json) == ([30], 1, 1, 1, "k.json")

    assert f"{prog}: --seeds must be in [1, 1000], got 1001" == _refused(estimate_stiffness.main, ["--seeds=1001"])
    assert "--first_seed must be >= 0, got -1" in _refused(estimate_stiffness.main, ["--first_seed=-1"])
    assert "--workers must be >= 1, got 0" in _refused(estimate_stiffness.main, ["--workers=0"])
    assert "[45] in --sizes" in _refused(estimate_stiffness.main, ["--sizes=[45]"])


def test_replay_policy_flags():
    from lerobot_dextac.scripts import make_replay_policy

    prog = "lerobot-dextac-replay-policy"
    cfg = parse_cli(make_replay_policy.ReplayPolicyConfig, ["--out=ckpt"], prog)
    assert (cfg.out, cfg.syringe_ml, cfg.seed, cfg.start) == ("ckpt", 30, 0, "open")
    cfg = parse_cli(make_replay_policy.ReplayPolicyConfig,
                    ["--syringe_ml=60", "--seed=7", "--start=grasped", "--out=ckpt"], prog)
    assert (cfg.syringe_ml, cfg.seed, cfg.start) == (60, 7, "grasped")

    msg = _refused(make_replay_policy.main, ["--syringe_ml=25", "--out=ckpt"])
    assert msg == f"{prog}: unknown syringe size --syringe_ml=25; allowed: [20, 30, 50, 60]"
    assert "--start='closed'; allowed: ['open', 'grasped']" in _refused(
        make_replay_policy.main, ["--start=closed", "--out=ckpt"])
    assert "`out`" in _refused(make_replay_policy.main, ["--seed=1"])  # --out is required


def test_experiments_flags(tmp_path, capsys):
    from lerobot_dextac.experiments.plan import SUITES
    from lerobot_dextac.experiments.suite import SCALES
    from lerobot_dextac.scripts import experiments

    prog = "lerobot-dextac-experiments"
    cfg = parse_cli(experiments.ExperimentsConfig, ["--out=run"], prog)
    assert (cfg.suite, cfg.scale, cfg.workers, cfg.device, cfg.eval_batch_size, cfg.report_only) == (
        "all", "smoke", 1, "cpu", None, False)
    cfg = parse_cli(
        experiments.ExperimentsConfig,
        ["--suite=ablation_zero_shot", "--scale=paper", "--out=run", "--device=cuda", "--workers=8",
         "--eval_batch_size=10", "--report_only=true"],
        prog,
    )
    assert (cfg.suite, cfg.scale, cfg.device, cfg.workers, cfg.eval_batch_size, cfg.report_only) == (
        "ablation_zero_shot", "paper", "cuda", 8, 10, True)

    msg = _refused(experiments.main, ["--suite=tables", "--out=run"])
    assert msg == f"{prog}: unknown --suite='tables'; allowed: {', '.join(SUITES)}"
    assert f"unknown --scale='huge'; allowed: {', '.join(SCALES)}" in _refused(
        experiments.main, ["--scale=huge", "--out=run"])
    assert "unknown --device='tpu'; allowed: cpu, cuda, mps" in _refused(
        experiments.main, ["--device=tpu", "--out=run"])
    assert "--eval_batch_size must be >= 1, got 0" in _refused(experiments.main, ["--eval_batch_size=0", "--out=r"])
    assert "--workers must be >= 1, got 0" in _refused(experiments.main, ["--workers=0", "--out=run"])
    assert "`out`" in _refused(experiments.main, ["--suite=all"])  # --out is required

    # The --help text names every suite and scale (its comments are written out by hand).
    with pytest.raises(SystemExit):
        experiments.main(["--help"])
    text = " ".join(capsys.readouterr().out.split())
    assert all(name in text for name in (*SUITES, *SCALES)), text

    # --report_only=true on a fresh folder runs no stage and writes the report of none.
    out = tmp_path / "exp"
    assert experiments.main(["--suite=ablation", "--scale=smoke", f"--out={out}", "--report_only=true"]) == 0
    assert "0 of " in capsys.readouterr().out and (out / "report.md").is_file()
    assert not any(p.is_dir() for p in out.iterdir())  # no stage folder: nothing ran
