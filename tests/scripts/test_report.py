"""lerobot-dextac-report on small fake eval dirs: counts, seed trimming, consistency checks, errors."""

from __future__ import annotations

import json

import pytest

from lerobot_dextac.scripts.report import ReportConfig, ReportError, load_run, main, report


def _write_run(root, controller, outcomes_by_size, pc_by_size=None, n_by_size=None, split=2, physics="abc123"):
    """A fake lerobot-eval output dir: eval_info.json + outcome records spread over ``split`` worker files."""
    root.mkdir(parents=True)
    rec_dir = root / "dextac_outcomes"
    rec_dir.mkdir()
    per_group = {}
    files = [open(rec_dir / f"episodes_{i}_0.jsonl", "w") for i in range(split)]
    for size, outcomes in outcomes_by_size.items():
        n = len(outcomes) if n_by_size is None else n_by_size[size]
        succ = sum(o == "success" for o in outcomes[:n])
        pc = 100.0 * succ / n if pc_by_size is None else pc_by_size[size]
        per_group[f"dextac_syringe_{size}ml"] = {"pc_success": pc, "n_episodes": n}
        for i, o in enumerate(outcomes):
            rec = {"env": "dextac_syringe", "syringe_ml": size, "controller": controller, "seed": 1000 + i,
                   "physics_version": physics, "outcome": o, "success": o == "success", "reason": f"because {o}",
                   "mean_force_error_n": {"thumb": 1.0, "index": 0.5, "middle": None},
                   "mean_cop_error_mm": {"thumb": 2.0, "index": 1.0, "middle": 0.0}}
            files[i % split].write(json.dumps(rec) + "\n")
    for f in files:
        f.close()
    (root / "eval_info.json").write_text(json.dumps({"per_group": per_group, "overall": {}}))
    return root


def test_table_counts_and_rates(tmp_path, capsys):
    pos = _write_run(tmp_path / "pos", "position", {30: ["failure", "partial", "partial", "failure"]})
    fcop = _write_run(tmp_path / "fcop", "force_cop", {30: ["success", "success", "partial", "success"],
                                                       50: ["success", "failure"]})
    assert main([f"--eval_dirs=[{pos},{fcop}]", f"--json={tmp_path / 't.json'}"]) == 0
    out = capsys.readouterr().out
    lines = out.splitlines()
    assert "30 mL F/P/S" in lines[0] and "50 mL F/P/S" in lines[0]
    assert "Wilson 95 %" in lines[0]
    # 0 of 4 and 4 of 6 successes: Wilson 95 % intervals [0, 49.0] % and [30.0, 90.3] % (z = 1.96).
    assert lines[1].split() == ["position", "2/2/0", "0/0/0", "0.0", "[0.0,", "49.0]"]
    assert lines[2].split() == ["force_cop", "0/1/3", "1/0/1", "66.7", "[30.0,", "90.3]"]
    assert lines[3] == "physics version: abc123"
    rows = json.loads((tmp_path / "t.json").read_text())
    assert [r["label"] for r in rows] == ["position", "force_cop"]
    assert rows[0]["mean_force_error_n"] == pytest.approx(0.75)  # the None (no reading) is left out
    assert rows[1]["counts"]["30"] == {"failure": 0, "partial": 1, "success": 3}


def test_surplus_episodes_of_the_last_batch_are_dropped(tmp_path):
    # n_episodes=3 with batch_size=2: lerobot-eval ran 4 episodes (seeds 1000-1003) and counted 3.
    run = _write_run(tmp_path / "r", "force", {30: ["partial", "success", "failure", "success"]}, n_by_size={30: 3})
    loaded = load_run(run)
    assert [r["seed"] for r in loaded["sizes"][30]] == [1000, 1001, 1002]
    _, (s,) = report([str(run)])
    assert s["counts"][30] == {"failure": 1, "partial": 1, "success": 1}


def test_labels_and_duplicate_modes(tmp_path):
    a = _write_run(tmp_path / "a", "force", {30: ["success"]})
    b = _write_run(tmp_path / "b", "force", {30: ["failure"]})
    _, rows = report([str(a), str(b)])
    assert [r["label"] for r in rows] == ["force (a)", "force (b)"]
    _, rows = report([str(a), str(b)], labels=["w/o CoP", "w/o CoP 2"])
    assert [r["label"] for r in rows] == ["w/o CoP", "w/o CoP 2"]
    with pytest.raises(ReportError, match="2 eval dirs"):
        report([str(a), str(b)], labels=["one"])


def test_runs_of_one_mode_and_different_sizes_make_one_row(tmp_path, capsys):
    f30 = _write_run(tmp_path / "f30", "force", {30: ["success", "partial"]})
    f60 = _write_run(tmp_path / "f60", "force", {60: ["success", "success", "failure"]})
    c30 = _write_run(tmp_path / "c30", "force_cop", {30: ["success", "success"]})
    assert main([f"--eval_dirs=[{f30},{c30},{f60}]"]) == 0
    lines = capsys.readouterr().out.splitlines()
    assert lines[1].split() == ["force", "0/1/1", "1/0/2", "60.0", "[23.1,", "88.2]"]
    assert lines[2].split() == ["force_cop", "0/0/2", "0/0/0", "100.0", "[34.2,", "100.0]"]
    _, rows = report([str(f30), str(f60)], labels=["w/o CoP", "w/o CoP"])
    assert len(rows) == 1 and rows[0]["n_episodes"] == 5 and set(rows[0]["counts"]) == {30, 60}
    with pytest.raises(ReportError, match="same syringe size"):
        report([str(f30), str(c30)], labels=["same", "same"])


def test_records_disagreeing_with_eval_info_are_an_error(tmp_path):
    run = _write_run(tmp_path / "r", "force_cop", {30: ["success", "failure"]}, pc_by_size={30: 100.0})
    with pytest.raises(ReportError, match=r"records give 1/2 successes but eval_info.json pc_success = 100.0"):
        load_run(run)


def test_missing_or_duplicate_records(tmp_path, capsys):
    run = _write_run(tmp_path / "few", "force", {30: ["success"]}, n_by_size={30: 2})
    with pytest.raises(ReportError, match="counts 2 episodes but only 1"):
        load_run(run)
    dup = _write_run(tmp_path / "dup", "force", {30: ["success"]})
    (dup / "dextac_outcomes" / "episodes_9_0.jsonl").write_text(
        (dup / "dextac_outcomes" / "episodes_0_0.jsonl").read_text())
    with pytest.raises(ReportError, match="two records of 30 mL seed 1000"):
        load_run(dup)
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main([f"--eval_dirs=[{empty}]"]) == 2
    assert "no outcome records" in capsys.readouterr().err


def test_bad_record_lines(tmp_path):
    run = _write_run(tmp_path / "r", "force", {30: ["success"]})
    with open(run / "dextac_outcomes" / "episodes_0_0.jsonl", "a") as fh:
        fh.write('{"syringe_ml": 30, "seed": 5, "outcome": "meh"}\n')
    with pytest.raises(ReportError, match="unknown outcome 'meh'"):
        load_run(run)
    (run / "dextac_outcomes" / "episodes_0_0.jsonl").write_text("not json\n")
    with pytest.raises(ReportError, match="not an outcome record"):
        load_run(run)


def test_records_folder_without_eval_info(tmp_path):
    run = _write_run(tmp_path / "r", "position", {30: ["failure", "partial"]})
    (run / "eval_info.json").unlink()
    _, (s,) = report([str(run / "dextac_outcomes")])
    assert s["n_episodes"] == 2 and s["success_rate_pc"] == 0.0


def test_two_physics_versions_never_share_a_table(tmp_path):
    a = _write_run(tmp_path / "a", "force", {30: ["success"]}, physics="aaa")
    b = _write_run(tmp_path / "b", "force_cop", {30: ["success"]}, physics="bbb")
    with pytest.raises(ReportError, match=r"2 physics versions \['aaa', 'bbb'\]"):
        report([str(a), str(b)])


def test_flags_labels_and_reasons(tmp_path, capsys):
    """draccus flags: the eval dirs and labels as lists (labels may hold spaces, slashes and brackets)."""
    a = _write_run(tmp_path / "a", "force", {30: ["success", "failure"]})
    b = _write_run(tmp_path / "b", "force_cop", {30: ["success"]})
    assert main([f"--eval_dirs=[{a},{b}]", "--labels=[force (w/o CoP),force_cop (DexTac)]", "--reasons=true"]) == 0
    out = capsys.readouterr().out
    assert out.splitlines()[1].startswith("force (w/o CoP) ") and "because failure" in out
    cfg = ReportConfig(eval_dirs=[str(a)])
    assert cfg.labels is None and cfg.reasons is False and cfg.json is None


@pytest.mark.parametrize(
    "argv, message",
    [
        (["--eval_dirs=[]"], r"--eval_dirs=\[\] names no folder"),
        (["--eval_dirs=[a,b]", "--labels=[one]"], r"--labels=\['one'\] gives 1 labels for 2 eval dirs"),
        (["--eval_dirs=[a]", "--reasons=maybe"], "'maybe'"),
        ([], "eval_dirs"),
    ],
)
def test_bad_flags_exit_naming_the_value(argv, message):
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-report: .*" + message):
        main(argv)
