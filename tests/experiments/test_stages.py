"""Resumable stages: reuse, redo, refuse; a killed stage never counts as done; a continued one counts every part."""

import json
import os
import time

import pytest

from lerobot_dextac.experiments.stages import STAGE_FILE, STARTED_FILE, Runner, Stage, StageError, cpu_description


def _stages(calls, value="a", fail=False):
    def run_a(d, st):
        calls.append("a")
        (d / "out.txt").write_text(value)

    def run_b(d, st):
        calls.append("b")
        st.record_command(["b", f"--fail={fail}"])
        if fail:
            raise RuntimeError("killed halfway")
        (d / "out.txt").write_text("b")

    def check(d):
        return "" if (d / "out.txt").is_file() else "out.txt missing"

    a = Stage("a", {"value": value}, run_a, check, cost_s=1.0, seeds=[1000])
    b = Stage("b", {"input": a.hash}, run_b, check, cost_s=1.0)
    return [a, b]


def test_finished_stages_are_reused_and_bad_outputs_redone(tmp_path):
    calls, log = [], []
    recs = Runner(tmp_path, _stages(calls), log=log.append).run()
    assert calls == ["a", "b"] and recs["a"]["status"] == "done" and recs["a"]["seeds"] == [1000]
    body = json.loads((tmp_path / "a" / STAGE_FILE).read_text())
    assert body["config"] == {"value": "a"} and "git_commit" in body["versions"] and body["wall_s"] >= 0
    Runner(tmp_path, _stages(calls), log=log.append).run()
    assert calls == ["a", "b"]  # nothing redone
    assert any("reused" in m for m in log)
    (tmp_path / "b" / "out.txt").unlink()  # a corrupt output: that stage alone is redone
    Runner(tmp_path, _stages(calls), log=log.append).run()
    assert calls == ["a", "b", "b"]
    assert any("outputs are bad (out.txt missing)" in m for m in log)


def test_a_changed_configuration_is_refused_naming_the_stage(tmp_path):
    Runner(tmp_path, _stages([]), log=lambda m: None).run()
    calls = []
    with pytest.raises(StageError, match="stage a: .* another configuration"):
        Runner(tmp_path, _stages(calls, value="changed"), log=lambda m: None).run()
    assert calls == []  # refused before any work


def test_a_killed_stage_is_not_done_and_reruns(tmp_path):
    calls = []
    with pytest.raises(StageError, match="stage b failed: RuntimeError: killed halfway"):
        Runner(tmp_path, _stages(calls, fail=True), log=lambda m: None).run()
    assert not (tmp_path / "b" / STAGE_FILE).exists() and (tmp_path / "a" / STAGE_FILE).exists()
    rec = Runner(tmp_path, _stages(calls), log=lambda m: None).run()["b"]
    assert calls == ["a", "b", "b"]  # a reused, b run again from a clean folder
    assert rec["commands"] == [["b", "--fail=False"]]  # the wiped attempt's command is not the record's


def test_a_continued_stage_records_the_wall_time_of_every_part(tmp_path):
    tries = []

    def run(d, st):
        tries.append(d)
        st.record_command(["train", f"--part={len(tries)}"])
        (d / "progress.txt").write_text(str(len(tries)))
        if len(tries) < 3:
            raise RuntimeError("stopped part way")
        (d / "out.txt").write_text("done")

    def stage():
        return Stage("train", {"steps": 2}, run, lambda d: "" if (d / "out.txt").is_file() else "no out.txt",
                     resumable=True)

    d = tmp_path / "train"
    first_started = None
    for part_s in (60.0, 40.0):  # two parts stopped part way, each its started.json write to its last write
        with pytest.raises(StageError, match="stopped part way"):
            Runner(tmp_path, [stage()], log=lambda m: None).run()
        first_started = first_started or json.loads((d / STARTED_FILE).read_text())["first_started"]
        time.sleep(1.1)  # the parts' starts, kept to the second, differ
        t = (d / "progress.txt").stat().st_mtime
        os.utime(d / STARTED_FILE, (t - part_s, t - part_s))
    log = []
    rec = Runner(tmp_path, [stage()], log=log.append).run()["train"]
    assert (d / "progress.txt").read_text() == "3"  # the same folder each time, never wiped
    assert rec["wall_s_earlier_parts"] == pytest.approx(100.0, abs=0.2)
    assert 100.0 <= rec["wall_s"] < 100.0 + 30.0
    assert rec["first_started"] == first_started != rec["started"]  # the first part's start, kept across parts
    assert rec["commands"] == [["train", f"--part={k}"] for k in (1, 2, 3)]  # every part's command, in order
    assert any("with its earlier parts" in m for m in log)


def test_the_eta_is_scaled_by_what_reused_stages_of_the_same_kind_took(tmp_path):
    def stage(name):
        return Stage(name, {"n": name}, lambda d, st: (d / "out.txt").write_text("x"),
                     lambda d: "" if (d / "out.txt").is_file() else "no out.txt", cost_s=1.0)

    Runner(tmp_path, [stage("eval_a")], log=lambda m: None).run()
    rec_file = tmp_path / "eval_a" / STAGE_FILE
    rec = json.loads(rec_file.read_text())
    rec_file.write_text(json.dumps({**rec, "wall_s": 120.0}))  # an earlier run took 120x its estimate
    log = []
    Runner(tmp_path, [stage("eval_a"), stage("eval_b"), stage("train_c")], log=log.append).run()
    eval_b = next(m for m in log if "eval_b] running" in m)
    train_c = next(m for m in log if "train_c] running" in m)
    assert "this stage ~2.0 min, ETA 2.0 min" in eval_b  # 120 s per estimated second of its kind
    assert "this stage ~0.0 min" in train_c  # another kind: its own estimate, unscaled


def test_the_cpu_is_named_with_its_widest_units(tmp_path):
    info = tmp_path / "cpuinfo"
    info.write_text("processor\t: 0\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2 fma\n\n"
                    "processor\t: 1\nmodel name\t: AMD EPYC\nflags\t\t: fpu sse2 avx avx2 fma\n")
    assert cpu_description(info) == f"AMD EPYC, {os.cpu_count()} cores, AVX2"
    info.write_text("model name\t: Intel Xeon\nflags\t\t: avx2 avx512f avx512_bf16 amx_bf16 amx_tile\n")
    assert cpu_description(info).endswith(", AMX bf16")
    assert cpu_description(tmp_path / "missing").endswith(" cores")  # no cpuinfo (not Linux): model and cores
