from lerobot_dextac.experiments.report import curve_table, learning_curves, training_figure

LOG = (
    "Training:   2%|▎ | 50/2000 [00:56<42:50]\rINFO 2026-12-15 13:28:22 ot_train.py:641 step:50 smpl:400 ep:4 "
    "loss:8.753 grdn:158.3 lr:1.0e-04 l1_loss:0.701 l1_delta_q:0.681 l1_force:0.760 l1_cop:0.707 kld_loss:0.805\n"
    "INFO ot_train.py:641 step:100 smpl:800 loss:3.210 l1_delta_q:0.460 l1_force:0.743 l1_cop:0.677 kld_loss:0.264\n"
    "INFO step:100 smpl:800 loss:3.000 l1_delta_q:0.450\n"  # a resumed run logs the step again: the last one counts
    "INFO Checkpoint policy after step 100\n"
    "Training:  53%|#5 | 1050/2000 [10:00<09:00]INFO ot_train.py:641 step:1K smpl:8K loss:0.500 l1_cop:0.300\n"
    "INFO ot_train.py:641 step:2K smpl:16K loss:0.400\n"  # rounded, no counter: the step is unknown, skipped
)


def test_learning_curves_are_read_from_lerobot_train_logs(tmp_path):
    (tmp_path / "train_dextac").mkdir()
    (tmp_path / "train_dextac" / "log.txt").write_text(LOG)
    (tmp_path / "train_empty").mkdir()
    (tmp_path / "train_empty" / "log.txt").write_text("INFO nothing logged yet\n")
    curves = learning_curves(tmp_path)
    assert list(curves) == ["dextac"]
    assert curves["dextac"]["loss"] == [(50, 8.753), (100, 3.0), (1050, 0.5)]
    assert curves["dextac"]["l1_force"] == [(50, 0.760), (100, 0.743)]
    assert "l1_loss" not in curves["dextac"]  # only the listed terms, not a prefix match
    assert "| dextac | 50-1050 | 8.753 -> 0.500 |" in "\n".join(curve_table(curves))
    assert (tmp_path / training_figure(curves, tmp_path)).read_bytes()[:4] == b"\x89PNG"
    assert training_figure({}, tmp_path) is None


def test_a_resumed_training_continues_its_curve_from_the_checkpoint(tmp_path):
    """The resumed run's bar counts 1..500 of the 500 steps left; its points are steps 1501..2000, and the
    first run's step-50 point stays."""
    log = ("INFO ot_train.py:441 cfg.steps=2000 (2K)\n"
           "Training:   2%| | 50/2000 [00:56<42:50]INFO ot_train.py:641 step:50 smpl:400 loss:8.000\n"
           "Training:  75%| | 1500/2000 [67:11<26:32]INFO ot_train.py:641 step:2K smpl:12K loss:0.363\n"
           "INFO ot_train.py:687 Checkpoint policy after step 1500\n"
           "INFO ot_train.py:441 cfg.steps=2000 (2K)\n"
           "INFO ot_train.py:489 Resuming data order at epoch 1, sample 3792\n"
           "Training:  10%| | 50/500 [02:30<22:30]INFO ot_train.py:641 step:2K smpl:12K loss:0.347\n"
           "Training: 100%| | 500/500 [22:00<00:00]INFO ot_train.py:641 step:2K smpl:16K loss:0.304\n")
    (tmp_path / "train_seed1001").mkdir()
    (tmp_path / "train_seed1001" / "log.txt").write_text(log)
    assert learning_curves(tmp_path)["seed1001"]["loss"] == [(50, 8.0), (1500, 0.363), (1550, 0.347),
                                                            (2000, 0.304)]


def test_reasons_table_groups_outcomes_without_their_numbers():
    from lerobot_dextac.experiments.report import reason_kind, reasons_table

    assert reason_kind("plunger depressed 72% of its stroke") == "plunger depressed N% of its stroke"
    assert reason_kind("syringe slipped from the grasp (6.1 mm)") == "syringe slipped from the grasp (N mm)"
    recs = [{"outcome": "partial", "reason": "plunger depressed 72% of its stroke", "plunger_fraction": 0.72},
            {"outcome": "partial", "reason": "plunger depressed 64% of its stroke", "plunger_fraction": 0.64},
            {"outcome": "success", "reason": "plunger fully depressed", "plunger_fraction": 1.0}]
    results = {"DexTac": {30: recs}, "w/o CoP": {30: []}, "w/o Tactile": {}}
    rows = reasons_table(results, [30])
    assert rows[2] == ("| DexTac | 30 mL | 0.79 | partial: plunger depressed N% of its stroke (2); "
                       "success: plunger fully depressed (1) |")
    assert len(rows) == 3  # policies without records get no row
