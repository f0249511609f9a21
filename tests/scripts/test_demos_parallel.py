"""lerobot-dextac-demos --workers: seed ranges in separate processes, merged with LeRobot's aggregate, give
the dataset one process writes."""

import json
import os
import subprocess
import sys

import numpy as np
import pytest

DEMOS = [sys.executable, "-m", "lerobot_dextac.scripts.demos", "--sizes=[30]", "--dataset.num_episodes=3", "--seed=5",
         "--image_hw=[48,64]", "--max_frames=20", "--start=grasped",
         "--dataset.video=false"]  # PNG: frames compared bit for bit
ENV = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}


@pytest.mark.slow
def test_two_workers_write_what_one_process_writes(tmp_path):
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets import integrity

    for name, extra in (("one", []), ("two", ["--workers=2"])):
        run = subprocess.run(
            [*DEMOS, f"--dataset.root={tmp_path / name / 'dextac_30ml'}", *extra],
            capture_output=True,
            text=True,
            env=ENV,
            timeout=600,
        )
        assert run.returncode == 0, run.stderr[-3000:]
    roots = [tmp_path / name / "dextac_30ml" for name in ("one", "two")]
    one, two = (LeRobotDataset("local/dextac_30ml", root=r) for r in roots)
    assert one.meta.total_episodes == two.meta.total_episodes == 3 and len(one) == len(two) == 60
    a, b = one.hf_dataset.with_format(None), two.hf_dataset.with_format(None)
    for key in one.meta.features:
        if one.meta.features[key]["dtype"] == "image":
            continue
        assert np.array_equal(np.asarray(a[key]), np.asarray(b[key])), key
    for i in (0, 25, 59):  # images decoded through LeRobot, across the part boundary (episode 2 = part 2)
        x, y = one[i], two[i]
        for key in one.meta.camera_keys:
            assert bool((x[key] == y[key]).all()), (i, key)
    s1, s2 = (json.loads((r / "meta" / "stats.json").read_text()) for r in roots)
    for key in ("action", "observation.state", "observation.images.fixed_rgb"):
        np.testing.assert_allclose(s1[key]["mean"], s2[key]["mean"], rtol=1e-6, atol=1e-7)
        np.testing.assert_allclose(s1[key]["std"], s2[key]["std"], rtol=1e-5, atol=1e-6)
    log = [json.loads(x) for x in (roots[1] / "meta" / "dextac_episodes.jsonl").read_text().splitlines()]
    assert [e["seed"] for e in log] == [5, 6, 7] and [e["episode_index"] for e in log] == [0, 1, 2]
    assert not (tmp_path / "two" / ".dextac_30ml.parts").exists()
    rep = integrity.check_dataset(roots[1], "local/dextac_30ml")
    assert rep.ok, rep.failures
    # Every episode's metadata row names the file it sits in, so the merged dataset can be aggregated again
    # (as the experiments' training dataset does); LeRobot 0.6.1 alone leaves names of missing files here.
    import pandas as pd

    for path in (roots[1] / "meta" / "episodes").glob("chunk-*/file-*.parquet"):
        rows = pd.read_parquet(path, columns=["meta/episodes/chunk_index", "meta/episodes/file_index"])
        assert {(int(c), int(f)) for c, f in rows.itertuples(index=False)} == {
            (int(path.parent.name[6:]), int(path.stem[5:]))
        }
    from lerobot_dextac.lerobot_compat import aggregate_datasets

    aggregate_datasets(["local/a", "local/b"], "local/ab", roots=roots, aggr_root=tmp_path / "ab",
                       concatenate_data=False)
    assert LeRobotDataset("local/ab", root=tmp_path / "ab").meta.total_episodes == 6


def test_workers_with_resume_is_refused(tmp_path):
    from lerobot_dextac.scripts.demos import main

    with pytest.raises(SystemExit, match="--resume appends in one process"):
        main(["--sizes=[30]", "--dataset.num_episodes=2", f"--dataset.root={tmp_path}", "--workers=2", "--resume=true"])


@pytest.mark.slow
def test_video_demos_print_no_encoder_chatter(tmp_path):
    """SVT-AV1 prints about 20 info lines per stream it opens (140 per episode): quiet unless SVT_LOG asks."""
    env = {k: v for k, v in ENV.items() if k != "SVT_LOG"}
    cmd = [
        sys.executable,
        "-m",
        "lerobot_dextac.scripts.demos",
        "--sizes=[30]",
        "--dataset.num_episodes=4",
        "--seed=5",
        "--image_hw=[48,64]",
        "--max_frames=12",
        "--workers=2",
        f"--dataset.root={tmp_path / 'd'}",
    ]
    run = subprocess.run(cmd, capture_output=True, text=True, env=env, timeout=600)
    assert run.returncode == 0, run.stderr[-3000:]
    assert "Svt[" not in run.stdout + run.stderr  # without SVT_LOG set: 561 lines here (checked)
