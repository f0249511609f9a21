"""Merging lerobot-eval outputs over disjoint seed ranges (``lerobot-dextac-merge-eval``)."""

from __future__ import annotations

import json

import pytest

from lerobot_dextac.envs.eval_merge import EvalMergeError, merge_eval_outputs
from lerobot_dextac.seed_ranges import split_seeds

GROUP = "dextac_syringe_30ml"


def _part(root, seeds, rewards, records_beyond=()):
    """A lerobot-eval --output_dir as LeRobot 0.6.1 writes it (per_task lists, aggregates), with the env's
    outcome records; ``records_beyond``: surplus episodes of a last, partly used batch."""
    root.mkdir(parents=True)
    successes = [r == 1.0 for r in rewards]
    info = {"per_task": [{"task_group": GROUP, "task_id": 0, "metrics": {
                "sum_rewards": rewards, "max_rewards": rewards, "successes": successes,
                "video_paths": [str(root / f"v{s}.mp4") for s in seeds], "predicted_video_paths": []}}],
            "per_group": {GROUP: {"n_episodes": len(seeds)}},
            "overall": {"n_episodes": len(seeds), "eval_s": 10.0 + len(seeds), "pc_success": 0.0}}
    (root / "eval_info.json").write_text(json.dumps(info))
    (root / "dextac_outcomes").mkdir()
    lines = [json.dumps({"seed": s, "outcome": {1.0: "success", 0.5: "partial", 0.0: "failure"}[r]})
             for s, r in zip(seeds, rewards, strict=False)]
    lines += [json.dumps({"seed": s, "outcome": "failure"}) for s in records_beyond]
    (root / "dextac_outcomes" / "episodes_1_a.jsonl").write_text("\n".join(reversed(lines)) + "\n")
    return root


def test_parts_merge_in_seed_order_with_lerobot_aggregates(tmp_path):
    b = _part(tmp_path / "b", [1003, 1004], [0.0, 1.0])
    a = _part(tmp_path / "a", [1000, 1001, 1002], [1.0, 0.5, 1.0], records_beyond=[1003])  # batch 2: 1003 ran too
    info = merge_eval_outputs([b, a], tmp_path / "all")
    (task,) = info["per_task"]
    assert task["metrics"]["max_rewards"] == [1.0, 0.5, 1.0, 0.0, 1.0]
    assert task["metrics"]["video_paths"][0].endswith("v1000.mp4")
    group = info["per_group"][GROUP]
    assert group["n_episodes"] == 5 and group["pc_success"] == pytest.approx(60.0)
    assert group["avg_max_reward"] == pytest.approx(3.5 / 5)
    assert info["overall"]["n_episodes"] == 5 and info["overall"]["eval_s"] == 13.0  # side by side: the longest
    assert [p["seeds"] for p in info["dextac_parts"]] == [[1000, 1001, 1002], [1003, 1004]]
    written = json.loads((tmp_path / "all" / "eval_info.json").read_text())
    assert written["per_group"] == info["per_group"]
    merged = [json.loads(x) for x in (tmp_path / "all" / "dextac_outcomes" / "merged.jsonl").read_text().splitlines()]
    assert [(r["seed"], r["outcome"]) for r in merged] == [(1000, "success"), (1001, "partial"), (1002, "success"),
                                                           (1003, "failure"), (1004, "success")]


def test_overlapping_seed_ranges_are_refused(tmp_path):
    a = _part(tmp_path / "a", [1000, 1001], [1.0, 1.0])
    b = _part(tmp_path / "b", [1001, 1002], [0.0, 1.0])
    with pytest.raises(EvalMergeError, match="seed 1001 was run by both"):
        merge_eval_outputs([a, b], tmp_path / "all")
    assert not (tmp_path / "all").exists()


def test_bad_parts_and_an_existing_output_are_refused(tmp_path):
    a = _part(tmp_path / "a", [1000], [1.0])
    with pytest.raises(EvalMergeError, match="no eval_info.json"):
        merge_eval_outputs([a, tmp_path / "missing"], tmp_path / "all")
    (a / "dextac_outcomes" / "episodes_1_a.jsonl").unlink()
    with pytest.raises(EvalMergeError, match="0 outcome records"):
        merge_eval_outputs([a], tmp_path / "all")
    c = _part(tmp_path / "c", [1005], [1.0])
    merge_eval_outputs([c], tmp_path / "all")
    with pytest.raises(EvalMergeError, match="exists"):
        merge_eval_outputs([c], tmp_path / "all")


def test_split_seeds_into_contiguous_ranges():
    assert split_seeds(1000, 5, 2) == [(1000, 3), (1003, 2)]
    assert split_seeds(1000, 2, 4) == [(1000, 1), (1001, 1)]
    with pytest.raises(ValueError, match="n_episodes >= 1"):
        split_seeds(1000, 0, 2)


def test_merge_cli_reports_the_error(tmp_path, capsys):
    from lerobot_dextac.scripts.merge_eval import main

    a = _part(tmp_path / "a", [1000, 1001], [1.0, 1.0])
    assert main([f"--parts=[{a},{a}]", f"--output_dir={tmp_path / 'all'}"]) == 1
    assert "seed 1000 was run by both" in capsys.readouterr().err


def test_merge_cli_flags(tmp_path, capsys):
    """draccus flags: --parts as a list, --output_dir; a bad or missing value exits naming it."""
    from lerobot_dextac.scripts.merge_eval import main

    a = _part(tmp_path / "a", [1000, 1001], [1.0, 1.0])
    b = _part(tmp_path / "b", [1002], [0.0])
    assert main([f"--parts=[{b},{a}]", f"--output_dir={tmp_path / 'all'}"]) == 0
    assert json.loads(capsys.readouterr().out)["overall"]["n_episodes"] == 3
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-merge-eval: --parts=\[\] names no folder"):
        main(["--parts=[]", f"--output_dir={tmp_path / 'x'}"])
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-merge-eval: .*`output_dir`"):
        main([f"--parts=[{a}]"])
    capsys.readouterr()
    # Without brackets: 0.1.0's one-item form, still taken (deprecated); then refused as no eval folder.
    assert main(["--parts=a_dir", f"--output_dir={tmp_path / 'x'}"]) == 1
    assert "a_dir has no eval_info.json" in capsys.readouterr().err
