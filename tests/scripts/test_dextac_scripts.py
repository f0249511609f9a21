"""Console scripts: lerobot-dextac-demos / -filter / -viz, rerun logging of --display_data, and (slow) the
real lerobot-record CLI for two short episodes."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import time
from pathlib import Path

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

import lerobot_dextac  # noqa: F401
from lerobot_dextac.features import CAMERAS, FINGERS, STATE_KEYS, marker_cloud_key, marker_valid_key

HW = (48, 64)
BIN = Path(sys.executable).parent


@pytest.fixture(scope="module")
def cli_demos(tmp_path_factory):
    from lerobot_dextac.scripts import demos

    root = tmp_path_factory.mktemp("cli")
    assert demos.main(["--sizes=[20,60]", "--dataset.num_episodes=1", f"--dataset.root={root}/dextac_{{size}}ml",
                       f"--image_hw=[{HW[0]},{HW[1]}]", "--start=grasped", "--max_frames=12"]) == 0
    return root


def test_demos_cli_writes_one_dataset_per_size(cli_demos):
    from lerobot.datasets import LeRobotDataset

    for size in (20, 60):
        ds = LeRobotDataset(f"local/dextac_{size}ml", root=cli_demos / f"dextac_{size}ml")
        assert ds.meta.total_episodes == 1 and len(ds) == 12
        assert ds.meta.robot_type == "gex_dextac"
        assert ds[0]["task"] == f"Grasp the {size} mL syringe and push its plunger to the stop"
        assert (cli_demos / f"dextac_{size}ml" / "README.md").is_file()


def test_demos_cli_rejects_bad_sizes(tmp_path):
    from lerobot_dextac.scripts import demos

    with pytest.raises(SystemExit, match="allowed"):
        demos.main(["--sizes=[25]", f"--dataset.root={tmp_path}"])
    assert not any(tmp_path.iterdir())


def test_filter_cli(cli_demos, tmp_path, capsys):
    from lerobot_dextac.scripts import filter_dataset

    assert filter_dataset.main([f"--src.root={cli_demos / 'dextac_20ml'}", f"--dataset.root={tmp_path / 'f'}",
                                "--threshold_deg=0"]) == 0
    out = json.loads(capsys.readouterr().out.strip().splitlines()[-1])
    assert out["kept_frames"] == out["src_frames"] == 12


def test_viz_writes_rrd_with_markers_cop_force_images(cli_demos, tmp_path):
    from lerobot_dextac.scripts import viz

    rrd = tmp_path / "ep0.rrd"
    out = viz.log_episode(cli_demos / "dextac_60ml", 0, save=str(rrd))
    assert out == {"frames_logged": 12, "markers": True, "cameras": 7, "rrd": str(rrd)}
    assert rrd.read_bytes()[:4] == b"RRF2"
    cli = shutil.which("rerun", path=str(BIN)) or shutil.which("rerun")
    if cli is None:
        pytest.skip("rerun CLI not found to inspect the .rrd")
    text = subprocess.run([cli, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "RERUN_ANALYTICS": "0"}).stdout
    # LeRobot's viewer (cameras, named action/state) and our tactile entities on its timelines.
    for entity in ("/tactile/thumb/markers", "/tactile/index/cop", "/force/middle", "/cop/thumb/x",
                   "observation.images.thumb_tactile_left", "observation.images.fixed_rgb", "/action", "/state"):
        assert entity in text, entity
    tables = subprocess.run([cli, "rrd", "print", "-vvv", str(rrd)], capture_output=True, text=True, timeout=60,
                            env={**os.environ, "RERUN_ANALYTICS": "0"}).stdout
    for view in ("[index markers]", "[force (N)]", "[observation.images.middle_tactile_right]"):  # ours + LeRobot's
        assert view in tables, view


def test_viz_cli_saves_under_lerobot_dataset_viz_names(cli_demos, tmp_path, capsys):
    """lerobot-dataset-viz's flags: --repo_id, --root, --episode_index, --save=true with --output_dir (the .rrd
    named as LeRobot's viewer names it); bad values exit naming them."""
    from lerobot_dextac.scripts import viz

    argv = [f"--root={cli_demos / 'dextac_60ml'}", "--repo_id=local/dextac_60ml", "--episode_index=0",
            "--save=true", f"--output_dir={tmp_path}", "--every=2"]
    assert viz.main(argv) == 0
    rrd = tmp_path / "local_dextac_60ml_episode_0.rrd"
    assert rrd.read_bytes()[:4] == b"RRF2" and str(rrd) in capsys.readouterr().out
    with pytest.raises(SystemExit, match=r"^lerobot-dextac-viz: episode 5 not in .* 0\.\.0"):
        viz.main([argv[0], "--episode_index=5", "--save=true", f"--output_dir={tmp_path}"])
    for bad, message in [
        (["--mode=web"], r"--mode='web' is not one of \['local', 'distant'\]"),
        (["--episode_index=-1"], "--episode_index must be >= 0, got -1"),
        (["--save=true"], "--save=true needs --output_dir"),
        (["--save=true", "--output_dir=o", "--mode=distant"], "--save=true writes a file .* choose one"),
        (["--web_port=70000"], r"--web_port=70000 is not a TCP port \(1..65535\)"),
        (["--grpc_port=9090"], "--web_port and --grpc_port are both 9090"),
        (["--every=0"], "--every must be >= 1"),
        (["--episode=-1"], "--episode_index must be >= 0, got -1"),  # 0.1.0's spelling, deprecated, still checked
    ]:
        with pytest.raises(SystemExit, match=rf"^lerobot-dextac-viz: {message}"):
            viz.main(["--root=r", *bad])


def test_displacement_colours():
    from lerobot_dextac.scripts.viz import displacement_colors

    c = displacement_colors(np.array([0.0, 0.5, 5.0, np.nan]))
    assert c.dtype == np.uint8 and tuple(c[0]) == (0, 60, 255) and tuple(c[2]) == (255, 60, 0)
    assert tuple(c[3]) == (128, 128, 128)


def test_display_data_logs_tactile_images_and_force(tmp_path):
    """What --display_data does with our observation: lerobot-record's display call (LeRobot's rerun logger,
    with the marker arrays it would draw as 415x3 images and 415 series left out), into a file sink."""
    import lerobot.scripts.lerobot_record as lerobot_record
    import rerun as rr
    from lerobot.datasets import create_initial_features
    from lerobot.processor import make_default_processors
    from lerobot.utils.rerun_visualization import log_rerun_data

    from lerobot_dextac.lerobot_compat.recording import install_record_array_features
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac
    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig
    from lerobot_dextac.teleoperators.gex_kinesthetic.gex_kinesthetic import GexKinesthetic

    robot = GexDextac(GexDextacConfig(world_id="t-display", fixed_camera_hw=HW, tactile_hw=HW, start="grasped"))
    teleop = GexKinesthetic(GexKinestheticConfig(world_id="t-display"))
    teleop.connect()
    robot.connect()
    rrd = tmp_path / "display.rrd"
    assert install_record_array_features()
    _, _, obs_pipeline = make_default_processors()
    lerobot_record.aggregate_pipeline_dataset_features(  # as record() folds the robot's features
        pipeline=obs_pipeline, initial_features=create_initial_features(observation=robot.observation_features))
    try:
        rr.init("display_test")
        rr.save(str(rrd))
        log_rerun_data.blueprint = None
        for _ in range(3):
            obs = robot.get_observation()
            act = teleop.get_action()
            robot.send_action(act)
            lerobot_record.log_visualization_data("rerun", observation=obs, action=act)
        rr.disconnect()
    finally:
        robot.disconnect()
        teleop.disconnect()
    cli = shutil.which("rerun", path=str(BIN)) or shutil.which("rerun")
    if cli is None:
        pytest.skip("rerun CLI not found to inspect the .rrd")
    text = subprocess.run([cli, "rrd", "print", str(rrd)], capture_output=True, text=True, timeout=60,
                          env={**os.environ, "RERUN_ANALYTICS": "0"}).stdout
    for entity in ("observation.thumb_tactile_left", "observation.thumb.force_n", "observation.index.cop_x_mm",
                   "action.middle.force_n", "/tactile/thumb/markers", "/tactile/middle/cop",  # + the robot's clouds
                   "observation.tactile.cop_valid"):
        assert entity in text, entity
    assert "markers_disp_10um" not in text and "markers_valid" not in text  # drawn as 3-D points instead
    tables = subprocess.run([cli, "rrd", "print", "-vvv", str(rrd)], capture_output=True, text=True,
                            timeout=60, env={**os.environ, "RERUN_ANALYTICS": "0"}).stdout
    assert "[thumb markers]" in tables, "the marker-cloud views were not added to LeRobot's live layout"


@pytest.mark.slow
def test_lerobot_record_cli_two_episodes(tmp_path):
    """The real lerobot-record CLI (plugin discovery, 30 Hz loop, video encoding) for 2 short episodes."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.sim.world import OPEN_HAND_Q

    exe = shutil.which("lerobot-record", path=str(BIN))
    assert exe, "lerobot-record not installed next to this python"
    root = tmp_path / "rec"
    cmd = [exe, "--robot.type=gex_dextac", "--teleop.type=gex_kinesthetic", "--dataset.repo_id=local/dextac_30ml",
           f"--dataset.root={root}", "--dataset.num_episodes=2", "--dataset.single_task=Inject the 30 mL syringe",
           "--dataset.push_to_hub=false", "--dataset.episode_time_s=1.5", "--dataset.reset_time_s=0.3",
           "--play_sounds=false", f"--robot.fixed_camera_hw=[{HW[0]},{HW[1]}]", f"--robot.tactile_hw=[{HW[0]},{HW[1]}]",
           f"--robot.marker_log_dir={tmp_path / 'marker_logs'}", "--robot.dataset_markers=false"]
    t0 = time.perf_counter()
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env={**os.environ, "MUJOCO_GL": "egl"})
    elapsed = time.perf_counter() - t0
    assert proc.returncode == 0, proc.stderr[-3000:]
    ds = LeRobotDataset("local/dextac_30ml", root=root)
    assert ds.meta.total_episodes == 2, elapsed
    feats = ds.meta.features
    assert feats["observation.state"]["names"] == list(STATE_KEYS)
    assert {f"observation.images.{c}" for c in CAMERAS} <= set(feats)
    assert all(feats[f"observation.images.{c}"]["dtype"] == "video" for c in CAMERAS)
    columns = ["episode_index", "frame_index", "timestamp", "observation.state"]
    tab = ds.hf_dataset.select_columns(columns).with_format("numpy")
    ep, ts, st = (np.asarray(tab[c]) for c in ("episode_index", "timestamp", "observation.state"))
    for e in (0, 1):
        rows = np.flatnonzero(ep == e)
        assert len(rows) >= 15, f"episode {e}: only {len(rows)} frames in 1.5 s"
        assert np.allclose(ts[rows], np.arange(len(rows)) / 30, atol=1e-4)
        # Each episode is its own demonstration: it starts from the open hand (the teleoperator started the
        # next seed when lerobot-record paused to save episode 0).
        assert np.allclose(st[rows[0], :11], OPEN_HAND_Q, atol=1e-3), st[rows[0], :11]
    item = ds[int(np.flatnonzero(ep == 1)[-1])]
    assert item["observation.images.middle_tactile_right"].shape == (3, *HW)
    assert np.isfinite(item["action"].numpy()).all()
    for f in FINGERS:
        assert f"{f}.force_n" in feats["action"]["names"]
    # The README's one-line follow-up: the robot's logged marker clouds joined in, frame by frame.
    add = subprocess.run(
        [str(BIN / "lerobot-dextac-add-markers"), f"--root={root}", f"--logs=[{tmp_path / 'marker_logs'}]"],
        capture_output=True,
        text=True,
        timeout=240,
    )
    assert add.returncode == 0, add.stderr[-3000:]
    report = json.loads(add.stdout)
    assert report["added"] and report["frames"] == len(ep) and report["consistency"]["ok"], report
    ds = LeRobotDataset("local/dextac_30ml", root=root)
    item = ds[int(np.flatnonzero(ep == 1)[0])]
    for f in FINGERS:
        assert item[marker_cloud_key(f)].shape == (415, 3) and item[marker_valid_key(f)].shape == (415,)
        assert np.isfinite(item[marker_cloud_key(f)].numpy()).all()
    # The filled dataset has the robot's default features (clouds declared): --resume=true adds an episode
    # that gets its clouds from lerobot-record itself; a second add-markers finds nothing to add.
    resume = [c for c in cmd if not c.startswith(("--dataset.num_episodes", "--robot.dataset_markers"))]
    proc = subprocess.run([*resume, "--dataset.num_episodes=1", "--resume=true"], capture_output=True, text=True,
                          timeout=240, env={**os.environ, "MUJOCO_GL": "egl"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    add = subprocess.run([str(BIN / "lerobot-dextac-add-markers"), f"--root={root}",
                          f"--logs=[{tmp_path / 'marker_logs'}]"], capture_output=True, text=True, timeout=240)
    assert add.returncode == 0 and not json.loads(add.stdout)["added"], add.stdout + add.stderr[-3000:]
    _assert_clouds_in_every_episode(root, 3)


def _assert_clouds_in_every_episode(root, episodes: int) -> None:
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.markers_from_log import marker_consistency
    from lerobot_dextac.datasets.schema import BIOTIP_META

    ds = LeRobotDataset("local/dextac_30ml", root=root)
    assert ds.meta.total_episodes == episodes and (root / BIOTIP_META).is_file()
    cols = ["episode_index", *(marker_valid_key(f) for f in FINGERS), *(marker_cloud_key(f) for f in FINGERS)]
    tab = ds.hf_dataset.select_columns(cols).with_format("numpy")
    ep = np.asarray(tab["episode_index"])
    for e in range(episodes):
        rows = np.flatnonzero(ep == e)
        assert len(rows) >= 5, (e, len(rows))  # a loaded machine runs the loop slower than 30 Hz
        for f in FINGERS:
            assert np.asarray(tab[marker_valid_key(f)])[rows].mean() > 0.9, (e, f)  # tracked, not zero-filled
    # Force and CoP recomputed from the stored clouds equal the stored state, frame by frame.
    report = marker_consistency(root, "local/dextac_30ml")
    assert report["ok"], report


@pytest.mark.slow
def test_lerobot_record_cli_writes_marker_clouds_and_resumes(tmp_path):
    """Stock lerobot-record writes the three clouds itself (no second step), with the reference clouds in
    meta/dextac_biotip.json; --resume=true adds an episode with its clouds."""
    exe = shutil.which("lerobot-record", path=str(BIN))
    root = tmp_path / "rec"
    cmd = [exe, "--robot.type=gex_dextac", "--teleop.type=gex_kinesthetic", "--dataset.repo_id=local/dextac_30ml",
           f"--dataset.root={root}", "--dataset.single_task=Inject the 30 mL syringe", "--dataset.push_to_hub=false",
           "--dataset.episode_time_s=3", "--dataset.reset_time_s=0.3", "--play_sounds=false",
           f"--robot.fixed_camera_hw=[{HW[0]},{HW[1]}]", f"--robot.tactile_hw=[{HW[0]},{HW[1]}]",
           "--robot.log_markers=false", "--dataset.num_episodes=1"]
    env = {**os.environ, "MUJOCO_GL": "egl"}
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    from lerobot_dextac.datasets import schema

    info = json.loads((root / "meta" / "info.json").read_text())
    assert schema.schema_differences(info["features"], schema.dataset_features(HW, HW, use_videos=True)) == []
    _assert_clouds_in_every_episode(root, 1)
    proc = subprocess.run([*cmd, "--resume=true"], capture_output=True, text=True, timeout=240, env=env)
    assert proc.returncode == 0, proc.stderr[-3000:]
    _assert_clouds_in_every_episode(root, 2)


def test_record_in_process_sensor_failure_keeps_saved_episode(tmp_path, monkeypatch):
    """lerobot-record's own record(): a BioTip failing in episode 2 raises a clear error; episode 1 stays
    saved and loadable, and the hand is left torque-off and disconnected."""
    from lerobot.configs.dataset import DatasetRecordConfig
    from lerobot.datasets import LeRobotDataset
    from lerobot.scripts.lerobot_record import RecordConfig, record

    from lerobot_dextac.robots.gex_dextac import sim_backend
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig

    seen = {}
    real_step = sim_backend.SimHandBackend.teach_step

    def failing_step(self, hold_frames=None):
        real_step(self, hold_frames)
        seen["backend"] = self
        if self.demo_index == 1 and self.sim.n_steps == 3:
            self.inject_sensor_fault("middle", "camera unplugged")

    monkeypatch.setattr(sim_backend.SimHandBackend, "teach_step", failing_step)
    cfg = RecordConfig(
        robot=GexDextacConfig(world_id="t-record-fault", fixed_camera_hw=(24, 32), tactile_hw=(24, 32)),
        teleop=GexKinestheticConfig(world_id="t-record-fault"),
        dataset=DatasetRecordConfig(
            repo_id="local/fault",
            root=str(tmp_path / "rec"),
            single_task="x",
            episode_time_s=2.5,  # room for the fault's 19 frames at well under 30 Hz on a loaded machine
            reset_time_s=0,
            num_episodes=3,
            push_to_hub=False,
            video=False,
            no_stamp=True,
        ),
        play_sounds=False,
    )
    with pytest.raises(sim_backend.SensorFault, match=r"middle fingertip failed: .*16 frames in a row"):
        record(cfg)  # a dead camera: 15 frames of its last good reading, then the fault
    ds = LeRobotDataset("local/fault", root=tmp_path / "rec")
    assert ds.meta.total_episodes == 1 and len(ds) > 0
    assert ds[len(ds) - 1]["observation.state"].shape == (20,)
    assert seen["backend"].sim is None, "robot disconnected"
    assert "t-record-fault" not in sim_backend.registered_worlds()


def test_record_into_root_with_other_schema_is_refused(cli_demos):
    """lerobot-record's record() on a root that holds a dataset of another schema: a clear error, and
    the saved episodes stay loadable (LeRobot's own checks; new root -> FileExistsError, resume -> schema)."""
    from lerobot.configs.dataset import DatasetRecordConfig
    from lerobot.datasets import LeRobotDataset
    from lerobot.scripts.lerobot_record import RecordConfig, record

    from lerobot_dextac.robots.gex_dextac import sim_backend
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig

    root = cli_demos / "dextac_20ml"
    before = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    for resume, err in ((False, FileExistsError), (True, ValueError)):
        cfg = RecordConfig(
            robot=GexDextacConfig(world_id="t-schema", fixed_camera_hw=(24, 32), tactile_hw=(24, 32)),
            teleop=GexKinestheticConfig(world_id="t-schema"),
            dataset=DatasetRecordConfig(
                repo_id="local/dextac_20ml",
                root=str(root),
                single_task="x",
                episode_time_s=0.3,
                reset_time_s=0,
                num_episodes=1,
                push_to_hub=False,
                video=False,
                no_stamp=True,
            ),
            play_sounds=False,
            resume=resume,
        )
        with pytest.raises(err):
            record(cfg)
    after = {p.relative_to(root): p.read_bytes() for p in root.rglob("*") if p.is_file()}
    assert after == before, "the existing dataset must not be modified"
    assert LeRobotDataset("local/dextac_20ml", root=root).meta.total_episodes == 1
    assert "t-schema" not in sim_backend.registered_worlds()


def test_check_sweep_names_and_ranges_are_checked():
    from lerobot_dextac.scripts.check import SWEEPS, parse_sweep, sweep_overrides

    assert parse_sweep("rest_friction=0.4,0.8") == ("rest_friction", [0.4, 0.8])
    assert parse_sweep("offset_lateral_mm=-6,0,6")[1] == [-6.0, 0.0, 6.0]
    with pytest.raises(ValueError, match="unknown sweep parameter 'stiction'.*rest_friction"):
        parse_sweep("stiction=1")
    with pytest.raises(ValueError, match=r"rest_friction: \[3.0\] outside its physical range \[0.2, 1.5\]"):
        parse_sweep("rest_friction=0.5,3")
    with pytest.raises(ValueError, match="needs values"):
        parse_sweep("axis_tilt_deg")
    assert {
        "rest_friction",
        "offset_lateral_mm",
        "offset_normal_mm",
        "servo_kp_scale",
        "goal_current_ma",
        "controller_k_scale",
        "axis_tilt_deg",
        "marker_noise_mm",
        "marker_dropout",
        "latency_frames",
    } <= set(SWEEPS)
    with pytest.raises(ValueError, match=r"latency_frames: \[1.5\] outside integers in \[0.0, 5.0\]"):
        parse_sweep("latency_frames=0,1.5")
    # A sweep value reaches the simulated tracker.
    sim_o, ctrl_o, offset = sweep_overrides(SWEEPS["marker_noise_mm"], 0.05)
    assert sim_o["tracking"].position_noise_mm == 0.05 and sim_o["tracking"].enabled and not ctrl_o and offset is None
    assert sweep_overrides(SWEEPS["latency_frames"], 2.0)[0]["tracking"].latency_frames == 2


def test_check_cli_refuses_a_bad_sweep():
    from lerobot_dextac.scripts import check

    with pytest.raises(SystemExit) as exc:
        check.main(["--sweep=offset_normal_mm=20", "--seeds=1"])
    assert "--sweep=offset_normal_mm: [20.0] outside its physical range [-10.0, 10.0] mm" in str(exc.value.code)


def test_viz_web_serves_a_viewer_for_a_remote_browser(cli_demos):
    """--mode=distant: rerun's web viewer over HTTP (and the recording over gRPC) for a machine without a display."""
    import socket
    import urllib.request

    def free_port():
        with socket.socket() as s:
            s.bind(("127.0.0.1", 0))
            return s.getsockname()[1]

    web, grpc = free_port(), free_port()
    proc = subprocess.Popen(
        [
            str(BIN / "lerobot-dextac-viz"),
            f"--root={cli_demos / 'dextac_20ml'}",
            "--mode=distant",
            f"--web_port={web}",
            f"--grpc_port={grpc}",
        ],
        stdout=subprocess.PIPE,
        stderr=subprocess.STDOUT,
        text=True,
        env={**os.environ, "RERUN_ANALYTICS": "0"},
    )
    try:
        page, t0 = None, time.time()
        while page is None and time.time() - t0 < 120 and proc.poll() is None:
            try:
                page = urllib.request.urlopen(f"http://127.0.0.1:{web}/", timeout=2).read().decode()
            except OSError:
                time.sleep(0.5)
        assert page is not None and "rerun" in page.lower(), proc.poll()
        with socket.create_connection(("127.0.0.1", grpc), timeout=5):
            pass  # the recording is served too
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    time.sleep(1)
    left = subprocess.run(
        ["pgrep", "-f", "--", f"web-viewer-port {web}"], capture_output=True, text=True, timeout=30
    ).stdout.split()
    assert not left, f"the rerun viewer outlived lerobot-dextac-viz: {left}"
