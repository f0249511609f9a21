"""gex_dextac robot: feature names/shapes, config checks, teaching and deployment behaviour, bad input."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import numpy as np
import pytest

import lerobot_dextac  # noqa: F401  (registers the plugin types)
from lerobot_dextac.features import ACTION_KEYS, CAMERAS, FINGERS, JOINT_KEYS, STATE_KEYS
from lerobot_dextac.robots.gex_dextac import sim_backend
from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig, opencv_camera
from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig

HW = (24, 32)


def make_pair(world_id, mode="teaching", connect_teleop=True, **robot_kw):
    from lerobot.robots import make_robot_from_config
    from lerobot.teleoperators import make_teleoperator_from_config

    robot = make_robot_from_config(GexDextacConfig(world_id=world_id, mode=mode, fixed_camera_hw=HW, tactile_hw=HW,
                                                   **robot_kw))
    teleop = make_teleoperator_from_config(GexKinestheticConfig(world_id=world_id, hold_frames=2,
                                                                new_demo_after_pause_s=None))
    if connect_teleop:
        teleop.connect()
    robot.connect()
    return robot, teleop


@pytest.fixture
def pair(request):
    robot, teleop = make_pair(f"t-{request.node.name}")
    yield robot, teleop
    robot.disconnect()
    teleop.disconnect()


def test_features_before_connect():
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

    robot = GexDextac(GexDextacConfig(fixed_camera_hw=(30, 40), tactile_hw=(20, 28)))
    obs, act = robot.observation_features, robot.action_features
    assert list(act) == list(ACTION_KEYS) and all(v is float for v in act.values())
    assert [k for k in obs if obs[k] is float] == list(STATE_KEYS)
    assert [k for k in obs if isinstance(obs[k], tuple)] == list(CAMERAS)
    assert obs["fixed_rgb"] == (30, 40, 3) and obs["index_tactile_right"] == (20, 28, 3)
    assert len(CAMERAS) == 7 and robot.cameras == {} and not robot.is_connected
    assert STATE_KEYS[:11] == JOINT_KEYS and "thumb.force_n" in obs and "middle.cop_y_mm" in obs


@pytest.mark.parametrize("field,value,match", [
    ("backend", "usb", "allowed"), ("mode", "replay", "allowed"), ("syringe_ml", 40, "allowed"),
    ("fps", 60, "30 Hz"), ("tactile_hw", (4, 4), r"\[8, 2048\]"), ("max_force_n", 0.0, "> 0"),
    ("start", "half", "allowed"),
])
def test_config_rejects_bad_values(field, value, match):
    with pytest.raises(ValueError, match=match):
        GexDextacConfig(**{field: value})


def test_teaching_observation_action_and_send(pair):
    robot, teleop = pair
    obs = robot.get_observation()
    assert set(obs) == set(robot.observation_features)
    for k in STATE_KEYS:
        assert isinstance(obs[k], float) and np.isfinite(obs[k])
    for cam in CAMERAS:
        assert obs[cam].shape == (*HW, 3) and obs[cam].dtype == np.uint8
    q0 = robot.backend.read_joints()
    action = teleop.get_action()
    assert list(action) == list(ACTION_KEYS)
    q1 = robot.backend.read_joints()
    # The taught action is the hand after the teacher's step, not before it.
    assert np.allclose([action[k] for k in JOINT_KEYS], q1) and not np.allclose(q0, q1)
    sent = robot.send_action(action)
    assert np.allclose(robot.backend.read_joints(), q1), "teaching-mode send_action must not move the hand"
    assert robot.backend.sim.n_steps == 1, "only the teleoperator advances the world in teaching mode"
    assert np.allclose([sent[k] for k in ACTION_KEYS], [action[k] for k in ACTION_KEYS])
    assert robot.backend.teaching and robot.backend.sim.teaching


def test_teleop_action_reports_contact_force():
    robot, teleop = make_pair("t-contact", start="grasped")
    try:
        for _ in range(5):
            robot.get_observation()
            a = teleop.get_action()
            robot.send_action(a)
        tips = robot.backend.read_state(images=False).fingertips
        for f in FINGERS:
            assert a[f"{f}.force_n"] == pytest.approx(tips[f].force_n) and a[f"{f}.force_n"] >= 0.0
        assert a["thumb.force_n"] > 0.1, "the thumb rests on the plunger in the grasped start"
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_next_demo_after_finish_and_hold():
    robot, teleop = make_pair("t-seq", seed=7)
    try:
        backend = robot.backend
        assert backend.seed == 7
        steps = 0
        while not backend.demo_finished():
            teleop.get_action()
            steps += 1
            assert steps < 460
        assert backend.seed == 7
        for _ in range(3):  # hold_frames=2: two held frames, then the reset happens on the third call
            teleop.get_action()
        assert backend.seed == 8 and backend.sim.config.seed == 8 and backend.sim.n_steps == 1
        assert len(backend.finished_outcomes) == 1 and backend.finished_outcomes[0]["outcome"] in ("success", "partial")
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_default_teacher_holds_until_next_episode():
    from lerobot.teleoperators import make_teleoperator_from_config

    robot, _ = make_pair("t-hold", connect_teleop=False)
    teleop = make_teleoperator_from_config(GexKinestheticConfig(world_id="t-hold"))  # hold_frames=None
    teleop.connect()
    try:
        backend = robot.backend
        while not backend.demo_finished():
            teleop.get_action()
            assert backend.sim.n_steps < 460
        end = backend.sim.n_steps
        q_end = backend.read_joints()
        for _ in range(60):  # 2 s more: still the same demonstration, hand held still and stable
            a = teleop.get_action()
        assert backend.seed == 0 and backend.sim.n_steps == end + 60 and not backend.sim.unstable_reason
        assert np.max(np.abs(backend.read_joints() - q_end)) < np.radians(3)
        assert all(np.isfinite(v) for v in a.values())
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_pause_between_calls_starts_next_demo():
    import time

    from lerobot.teleoperators import make_teleoperator_from_config

    robot, _ = make_pair("t-pause", connect_teleop=False)
    teleop = make_teleoperator_from_config(GexKinestheticConfig(world_id="t-pause", new_demo_after_pause_s=0.2))
    teleop.connect()
    try:
        for _ in range(3):
            teleop.get_action()
        assert robot.backend.seed == 0
        time.sleep(0.25)
        obs = robot.get_observation()  # first call of a loop: the new demonstration starts here
        assert robot.backend.seed == 1 and robot.backend.sim.n_steps == 0
        from lerobot_dextac.sim.world import OPEN_HAND_Q

        assert np.allclose([obs[k] for k in JOINT_KEYS], OPEN_HAND_Q)
        teleop.get_action()
        assert robot.backend.sim.n_steps == 1 and robot.backend.seed == 1
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_lerobot_record_episode_announcement_starts_next_demo(pair, caplog):
    import logging

    from lerobot_dextac.sim.world import OPEN_HAND_Q

    robot, teleop = pair
    caplog.set_level(logging.INFO)
    logging.info("Recording episode 0")  # lerobot-record's log_say before the first episode
    robot.get_observation()
    assert robot.backend.seed == 0, "nothing to restart before the first step"
    for _ in range(5):
        robot.get_observation()
        robot.send_action(teleop.get_action())
    logging.info("Reset the environment")  # other lerobot-record messages change nothing
    robot.get_observation()
    assert robot.backend.seed == 0
    logging.info("Recording episode 1")
    obs = robot.get_observation()
    assert robot.backend.seed == 1 and robot.backend.sim.n_steps == 0
    assert np.allclose([obs[k] for k in JOINT_KEYS], OPEN_HAND_Q)


def test_teaching_refuses_without_kinesthetic_teleop():
    robot, _ = make_pair("t-noteleop", connect_teleop=False)
    try:
        with pytest.raises(RuntimeError, match="gex_kinesthetic"):
            robot.get_observation()
        with pytest.raises(RuntimeError, match="gex_kinesthetic"):
            robot.send_action({k: 0.0 for k in ACTION_KEYS})
        sim_backend.attach_teleop("t-noteleop", "so101_leader")  # any other teleoperator type
        with pytest.raises(RuntimeError, match="so101_leader"):
            robot.get_observation()
    finally:
        sim_backend.detach_teleop("t-noteleop")
        robot.disconnect()
    assert "t-noteleop" not in sim_backend.registered_worlds()


def test_teleop_needs_teaching_robot():
    robot, teleop = make_pair("t-deploy-teleop", mode="deployment")
    try:
        with pytest.raises(RuntimeError, match="teaching mode"):
            teleop.get_action()
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_one_hand_per_world_id(pair):
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

    robot, _ = pair
    second = GexDextac(GexDextacConfig(world_id=robot.config.world_id, fixed_camera_hw=HW, tactile_hw=HW))
    with pytest.raises(RuntimeError, match="already has a connected"):
        second.connect()
    assert robot.world.backend is robot.backend


def test_bad_action_keys_and_values(pair):
    robot, _ = pair
    with pytest.raises(ValueError, match="missing"):
        robot.send_action({k: 0.0 for k in ACTION_KEYS[:-1]})
    bad = {k: 0.0 for k in ACTION_KEYS}
    bad["joint3.pos"] = float("nan")
    with pytest.raises(ValueError, match="joint3.pos"):
        robot.send_action(bad)


def test_deployment_clips_and_returns_what_was_sent():
    robot, _ = make_pair("t-deploy", mode="deployment", connect_teleop=False, max_joint_step_rad=0.05,
                         max_force_n=4.0, max_cop_mm=5.0)
    try:
        obs = robot.get_observation()  # deployment needs no teleoperator attached
        q = np.array([obs[k] for k in JOINT_KEYS])
        lower, upper = robot.backend.joint_limits()
        target = upper + 1.0  # far beyond every joint limit
        action = {**dict(zip(JOINT_KEYS, target, strict=True)),
                  "thumb.force_n": 50.0, "index.force_n": -3.0, "middle.force_n": 2.0,
                  "thumb.cop_x_mm": 30.0, "thumb.cop_y_mm": 40.0, "index.cop_x_mm": 1.0, "index.cop_y_mm": -2.0,
                  "middle.cop_x_mm": 0.0, "middle.cop_y_mm": 0.0}
        sent = robot.send_action(action)
        qs = np.array([sent[k] for k in JOINT_KEYS])
        assert np.all(qs <= upper + 1e-12) and np.all(qs >= lower - 1e-12)
        assert np.max(np.abs(qs - q)) <= 0.05 + 1e-9
        assert sent["thumb.force_n"] == 4.0 and sent["index.force_n"] == 0.0 and sent["middle.force_n"] == 2.0
        assert np.hypot(sent["thumb.cop_x_mm"], sent["thumb.cop_y_mm"]) == pytest.approx(5.0)
        assert (sent["index.cop_x_mm"], sent["index.cop_y_mm"]) == (1.0, -2.0)
        assert robot.backend.sim.n_steps == 1
        step = robot.last_controller_step  # the tactile controller (force_cop by default) made the targets
        assert step is not None and step.finger_modes  # it ran
        servo = robot.backend.sim.data.ctrl[robot.backend.sim._act]
        assert np.allclose(servo, step.q_target), "servo targets = what the controller sent"
        assert np.all(servo <= upper + 1e-12) and np.all(servo >= lower - 1e-12)
        for _ in range(10):  # the hand follows the (clipped) targets
            obs = robot.get_observation()
            robot.send_action(action)
        q_end = np.array([obs[k] for k in JOINT_KEYS])
        assert np.linalg.norm(q_end - np.clip(target, lower, upper)) < np.linalg.norm(q - np.clip(target, lower, upper))
    finally:
        robot.disconnect()


def test_deployment_position_mode_commands_the_joint_part():
    from lerobot_dextac.controller.config_tactile_controller import TactileControllerConfig

    robot, _ = make_pair("t-deploy-pos", mode="deployment", connect_teleop=False,
                         controller=TactileControllerConfig(mode="position"))
    try:
        obs = robot.get_observation()
        q = np.array([obs[k] for k in JOINT_KEYS])
        action = {**dict(zip(JOINT_KEYS, q + 0.02, strict=True)), **{k: 1.0 for k in ACTION_KEYS[11:]}}
        sent = robot.send_action(action)
        qs = np.array([sent[k] for k in JOINT_KEYS])
        np.testing.assert_allclose(robot.backend.sim.data.ctrl[robot.backend.sim._act], qs)
    finally:
        robot.disconnect()


def test_sensor_dropout_is_ridden_out_then_a_fault_torques_off():
    """A dropped BioTip frame repeats the last good one (max_held_sensor_frames in a row); one more is a
    SensorFault naming the fingertip, with the motors left torque-off."""
    robot, teleop = make_pair("t-fault", mode="deployment", connect_teleop=False, max_held_sensor_frames=3)
    try:
        good = robot.get_observation()
        assert not robot.backend.sim.teaching
        robot.backend.inject_sensor_fault("index")
        for _ in range(3):  # held: the last good reading, not 0 N (eq. (9) would press deeper on 0 N)
            held = robot.get_observation()
            assert held["index.force_n"] == good["index.force_n"] and held["index.cop_x_mm"] == good["index.cop_x_mm"]
            np.testing.assert_array_equal(held["index_tactile_left"], good["index_tactile_left"])
        robot.backend.clear_sensor_faults()  # the camera is back: the count starts again
        robot.get_observation()
        robot.backend.inject_sensor_fault("index")
        for _ in range(3):
            robot.get_observation()
        assert not robot.backend.sim.teaching
        with pytest.raises(sim_backend.SensorFault, match=r"index fingertip failed: .*4 frames in a row \(limit 3\)"):
            robot.get_observation()
        assert robot.backend.sim.teaching, "motors must be left torque-off after a sensor failure"
    finally:
        robot.disconnect()
        teleop.disconnect()


def test_real_backend_gets_our_fields(tmp_path):
    pytest.importorskip("lerobot_dextac.robots.gex_dextac.real_backend")
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

    real = RealHandConfig(port="/dev/ttyFAKE9", baudrate=57600, motor_ids=tuple(range(21, 32)),
                          joint_directions=(-1.0,) + (1.0,) * 10,
                          sensor_ids={"thumb": "t7", "index": "i7", "middle": "m7"})
    real.cameras["thumb_tactile_left"] = opencv_camera("/dev/video9")
    robot = GexDextac(
        GexDextacConfig(backend="real", real=real, fixed_camera_hw=(40, 50), tactile_hw=HW, calibration_dir=tmp_path)
    )
    backend = robot._make_backend()  # builds the config only; nothing is opened
    assert backend.config.port == "/dev/ttyFAKE9" and backend.config.baudrate == 57600
    assert backend.config.motor_ids == tuple(range(21, 32)) and backend.config.joint_directions[0] == -1.0
    assert str(backend.config.cameras[backend.config.fingertip_cameras("thumb")["left"]].index_or_path) == "/dev/video9"
    # LeRobot's own calibration path (Robot.calibration_fpath, id defaulting to the world id).
    assert backend.config.motor_calibration_path() == robot.calibration_fpath == tmp_path / "gx11.json"
    assert backend.config.stereo_calibration_path("index") == tmp_path / "biotip" / "i7.json"
    assert tuple(backend.config.tactile_hw) == HW and tuple(backend.config.fixed_camera_hw) == (40, 50)
    assert backend.config.teaching is True
