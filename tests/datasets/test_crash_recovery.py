"""A recording killed at any point keeps every completed episode: it loads (directly, or after
``lerobot-dextac-repair``), passes the integrity check, and ``--resume`` continues it."""

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from lerobot_dextac.datasets.schema import EPISODES_META

REPO = "local/dextac_30ml"
DEMOS = [sys.executable, "-m", "lerobot_dextac.scripts.demos", "--sizes=[30]", "--image_hw=[48,64]",
         "--max_frames=20", "--seed=5", "--start=grasped", "--dataset.video=false"]
ENV = {**os.environ, "MUJOCO_GL": "egl", "HF_HUB_OFFLINE": "1"}


def _logged(root) -> int:
    log = root / EPISODES_META
    return len(log.read_text().splitlines()) if log.is_file() else 0


def _recover_and_check(root, completed: int) -> int:
    """Repair (a no-op when nothing is broken), load, check; returns the episodes kept."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets import integrity
    from lerobot_dextac.scripts import repair

    assert repair.main([f"--root={root}", f"--repo_id={REPO}"]) == 0
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes >= completed  # every episode whose save completed survived
    assert len(ds) == ds.meta.total_frames == 20 * ds.meta.total_episodes
    rep = integrity.check_dataset(root, REPO)
    assert rep.ok, rep.failures
    return ds.meta.total_episodes


def _resume_to(root, total: int) -> None:
    from lerobot.datasets import LeRobotDataset

    have = LeRobotDataset(REPO, root=root).meta.total_episodes
    if have < total:
        run = subprocess.run(
            [*DEMOS, f"--dataset.num_episodes={total - have}", f"--dataset.root={root}", "--resume=true"],
            capture_output=True,
            text=True,
            timeout=600,
            env=ENV,
        )
        assert run.returncode == 0, run.stderr[-3000:]
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes == total
    log = [json.loads(x) for x in (root / EPISODES_META).read_text().splitlines()]
    assert [e["seed"] for e in log] == list(range(5, 5 + total))  # seeds continue where the dataset stopped


@pytest.mark.slow
@pytest.mark.parametrize("after_episodes,delay_s", [(1, 0.0), (1, 0.45), (2, 0.2)])
def test_kill_9_while_recording_keeps_completed_episodes(tmp_path, after_episodes, delay_s):
    rng = np.random.default_rng(after_episodes * 100 + int(delay_s * 100))
    root = tmp_path / "data" / "dextac_30ml"
    proc = subprocess.Popen(
        [*DEMOS, "--dataset.num_episodes=4", f"--dataset.root={root}"],
        env=ENV,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    t0 = time.time()
    while (
        _logged(root) < after_episodes and proc.poll() is None and time.time() - t0 < 900
    ):  # a loaded machine is slow to start
        time.sleep(0.02)
    time.sleep(delay_s + float(rng.uniform(0.0, 0.1)))
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=300)
    completed = _logged(root)
    assert completed >= after_episodes
    kept = _recover_and_check(root, completed)
    assert kept < 4  # it was killed before the end
    _resume_to(root, 4)


@pytest.mark.slow
def test_crash_while_saving_an_episode_is_repaired(tmp_path):
    """Killed inside the save of the second episode (its data written without a parquet footer, info.json
    already counting it, its metadata not yet on disk): the repair drops that episode alone."""
    root = tmp_path / "data" / "dextac_30ml"
    child = (
        "import os, sys\n"
        "from lerobot.datasets import dataset_writer\n"
        "orig = dataset_writer.DatasetWriter.finalize\n"
        "calls = []\n"
        "def crash(self):\n"
        "    if not getattr(self, '_finalized', False):  # the real closes, not __del__'s no-op\n"
        "        calls.append(1)\n"
        "    if len(calls) == 2:\n"
        "        os._exit(9)  # power cut: no cleanup, no finally\n"
        "    return orig(self)\n"
        "dataset_writer.DatasetWriter.finalize = crash\n"
        "from lerobot_dextac.scripts.demos import main\n"
        f"sys.exit(main({DEMOS[3:] + ['--dataset.num_episodes=3', f'--dataset.root={root}']!r}))\n"
    )
    run = subprocess.run([sys.executable, "-c", child], capture_output=True, text=True, timeout=600, env=ENV)
    assert run.returncode == 9, run.stderr[-3000:]
    info = json.loads((root / "meta" / "info.json").read_text())
    assert info["total_episodes"] == 2  # counts the episode whose files never closed

    from lerobot_dextac.datasets.repair import repair_dataset

    report = repair_dataset(root)
    assert report["episodes"] == 1 and report["dropped_episodes"] == [1] and report["info_said"] == 2
    assert any(m.startswith("data/") for m in report["moved_aside"])
    assert (root / ".repair").is_dir()  # moved aside, not deleted
    assert repair_dataset(root)["moved_aside"] == []  # idempotent
    _recover_and_check(root, 1)
    _resume_to(root, 3)


RECORD = [
    sys.executable,
    "-m",
    "lerobot.scripts.lerobot_record",
    "--config_path=configs/robot/sim_30ml.yaml",
    "--dataset.episode_time_s=1",
    "--dataset.no_stamp=true",
    "--robot.fixed_camera_hw=[48,64]",
    "--robot.tactile_hw=[48,64]",
    "--robot.start=grasped",
]


# lerobot-record's episodes last 1 s of wall time: on a slow or loaded machine that is a dozen frames, in
# which the grasped hand reaches only 0.3-0.6 N, a touch too light to change a 48x64 tactile image by the
# integrity check's margin. These tests are about what a kill leaves behind, so they skip that image check
# (image_frames_per_episode=0); force and CoP against the stored markers are still checked, and the image
# check runs on the demos' datasets (tests/datasets/test_dextac_datasets.py).
RECORD_IMAGE_CHECK_FRAMES = 0


def _default_sigint() -> None:
    # A suite started in the background of a non-interactive shell inherits SIGINT ignored (POSIX), and so
    # would the recorder: give it a person's Ctrl-C back.
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _record(root, episodes: int, *extra: str, log=None):
    return subprocess.Popen(
        [*RECORD, f"--dataset.root={root}", f"--dataset.num_episodes={episodes}", *extra],
        env=ENV,
        stdout=log or subprocess.DEVNULL,
        stderr=subprocess.STDOUT,
        cwd=Path(__file__).parents[2],
        preexec_fn=_default_sigint,
    )


@pytest.mark.slow
@pytest.mark.parametrize("video,sig", [(True, signal.SIGKILL), (False, signal.SIGKILL), (True, signal.SIGINT)])
def test_kill_during_stock_lerobot_record_keeps_completed_episodes(tmp_path, video, sig):
    """Stock ``lerobot-record`` keeps its parquet writers open across episodes: killed, the data file has no
    footer and no episode has metadata. ``lerobot-dextac-repair`` gives every saved episode back, and
    ``--resume=true`` continues the dataset. A Ctrl-C ends in the same state (LeRobot finalizes the
    dataset itself; the repair then has nothing to do unless the interrupt cut a save)."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets import integrity
    from lerobot_dextac.datasets.repair import repair_dataset

    rng = np.random.default_rng(7 if video else 8 + int(sig))
    root = tmp_path / "rec"
    log_path = tmp_path / "record.log"
    kill_after = int(rng.integers(2, 4))  # episodes whose save had completed when the kill came
    with log_path.open("wb") as log:
        proc = _record(root, 6, f"--dataset.video={str(video).lower()}", log=log)
        t0 = time.time()
        while (
            f"Recording episode {kill_after}" not in log_path.read_text(errors="replace")
            and proc.poll() is None
            and time.time() - t0 < 600
        ):
            time.sleep(0.02)
        time.sleep(float(rng.uniform(0.0, 1.2)))  # anywhere in the next episode, its save included
        proc.send_signal(sig)
        proc.wait(timeout=120)
    if sig == signal.SIGKILL:
        assert proc.returncode == -signal.SIGKILL, log_path.read_text()[-3000:]
        # What the user meets without the repair; which error depends on where the kill landed (a parquet file
        # without footer: pyarrow's ArrowInvalid; half-written metadata: a JSON or key error).
        with pytest.raises(Exception):  # noqa: B017
            LeRobotDataset(REPO, root=root)

    report = repair_dataset(root)
    assert report["salvaged"] or sig == signal.SIGINT, report
    kept = report["episodes"]
    assert kill_after <= kept <= kill_after + 1, report
    if sig == signal.SIGKILL:
        assert (root / ".repair" / "data").is_dir()  # the footerless original is kept aside
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes == kept and len(ds) == ds.meta.total_frames
    assert [ds.meta.episodes[e]["length"] for e in range(kept)] == [
        int((np.asarray(ds.hf_dataset["episode_index"]) == e).sum()) for e in range(kept)
    ]
    last = ds[len(ds) - 1]
    assert int(last["episode_index"]) == kept - 1 and last["observation.images.fixed_rgb"].shape == (3, 48, 64)
    rep = integrity.check_dataset(root, REPO, image_frames_per_episode=RECORD_IMAGE_CHECK_FRAMES)
    assert rep.ok, rep.failures
    # Numeric stats are rebuilt exactly as the recorder computed them (it wrote them for the episodes it
    # had saved before the kill; the repair set that file aside).
    if sig == signal.SIGKILL and report["info_said"] == kept:
        said = json.loads((root / ".repair" / "meta" / "stats.json").read_text())
        now = json.loads((root / "meta" / "stats.json").read_text())
        for key in ("action", "observation.state", "frame_index"):
            for stat in ("mean", "std", "min", "max"):
                np.testing.assert_allclose(now[key][stat], said[key][stat], rtol=1e-5, atol=1e-6)
    assert repair_dataset(root)["moved_aside"] == []  # idempotent

    with (tmp_path / "resume.log").open("wb") as log:
        proc = _record(root, 6 - kept, f"--dataset.video={str(video).lower()}", "--resume=true", log=log)
        assert proc.wait(timeout=600) == 0, (tmp_path / "resume.log").read_text()[-3000:]
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes == 6 and len(ds) == ds.meta.total_frames
    assert integrity.check_dataset(root, REPO, image_frames_per_episode=RECORD_IMAGE_CHECK_FRAMES).ok


def test_repair_refuses_a_folder_that_is_no_dataset(tmp_path, capsys):
    from lerobot_dextac.scripts import repair

    assert repair.main([f"--root={tmp_path}", "--check=false"]) == 1
    assert "not a LeRobot dataset" in capsys.readouterr().err
    cfg = repair.RepairConfig(root=str(tmp_path))
    assert cfg.repo_id == "local/dextac" and cfg.check
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-repair: .*'maybe' into a bool"):
        repair.main([f"--root={tmp_path}", "--check=maybe"])
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-repair: --repo_id must not be empty"):
        repair.main([f"--root={tmp_path}", "--repo_id="])
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-repair: .*`root`"):
        repair.main([])


@pytest.mark.parametrize("where", ["recording", "saving"])
def test_ctrl_c_keeps_completed_episodes(tmp_path, monkeypatch, where):
    """Ctrl-C (a real SIGINT to this process) while the second episode is recorded, or while it is being
    saved: the interrupt ends the recording; every episode whose save began is complete and loads."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets import integrity
    from lerobot_dextac.recording.demos import record_size
    from lerobot_dextac.robots.gex_dextac import sim_backend

    real_step, real_finalize = sim_backend.SimHandBackend.teach_step, LeRobotDataset.finalize
    state = {"finalized": 0}

    def step(self, hold_frames=None):
        real_step(self, hold_frames)
        if where == "recording" and self.demo_index == 1 and self.sim.n_steps == 5:
            signal.raise_signal(signal.SIGINT)

    def finalize(self):
        state["finalized"] += 1
        if where == "saving" and state["finalized"] == 2:  # inside the second episode's save
            signal.raise_signal(signal.SIGINT)
        return real_finalize(self)

    monkeypatch.setattr(sim_backend.SimHandBackend, "teach_step", step)
    monkeypatch.setattr(LeRobotDataset, "finalize", finalize)
    root = tmp_path / "dextac_30ml"
    inherited = signal.signal(signal.SIGINT, signal.default_int_handler)  # see _default_sigint
    try:
        with pytest.raises(KeyboardInterrupt):
            record_size(30, 4, root, REPO, image_hw=(48, 64), seed=5, max_frames=20, start="grasped")
    finally:
        signal.signal(signal.SIGINT, inherited)
    ds = LeRobotDataset(REPO, root=root)
    assert ds.meta.total_episodes == (1 if where == "recording" else 2) and len(ds) == 20 * ds.meta.total_episodes
    rep = integrity.check_dataset(root, REPO)
    assert rep.ok, rep.failures
