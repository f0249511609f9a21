"""Real GX11 backend against faithful stand-ins: LeRobot's real DynamixelMotorsBus and the real
Dynamixel SDK over a fake serial port that speaks protocol 2.0 (fake_dynamixel.py), and tactile
cameras that serve images rendered from known marker clouds through known stereo cameras."""

from __future__ import annotations

import numpy as np
import pytest
from fake_dynamixel import INST_SYNC_READ
from lerobot.cameras.opencv.configuration_opencv import OpenCVCameraConfig
from real_rig import REF, RIG
from real_rig import set_joint_angles as _set_joint_angles

from lerobot_dextac.features import DEFAULT_IMAGE_HW, FINGERS, JOINT_NAMES, PAPER_IMAGE_HW
from lerobot_dextac.hand_state import HandState
from lerobot_dextac.robots.gex_dextac import motors
from lerobot_dextac.robots.gex_dextac.config_real_hand import default_cameras, opencv_camera
from lerobot_dextac.robots.gex_dextac.real_backend import RealBackendConfig, RealHandBackend, RealHandError
from lerobot_dextac.servo import ServoSettings
from lerobot_dextac.tactile.biotip import read_markers
from lerobot_dextac.tactile.render import StereoRig
from lerobot_dextac.tactile.stereo import StereoCalibration, StereoCalibrationError
from lerobot_dextac.tactile.synthetic import press_cloud

TWO_PI_TICK = 2 * np.pi / 4096


# ---------------------------------------------------------------- conversions


def test_rad_ticks_roundtrip_both_ways():
    ticks = np.array([0, 1, 2047, 2048, 3000, 4095, -100, 5000, 1024, 3071, 2046])
    np.testing.assert_array_equal(motors.rad_to_ticks(motors.ticks_to_rad(ticks)), ticks)
    rng = np.random.default_rng(0)
    q = rng.uniform(-2.0, 2.0, 11)
    back = motors.ticks_to_rad(motors.rad_to_ticks(q))
    assert np.abs(back - q).max() <= 0.5 * TWO_PI_TICK + 1e-12  # half a tick (0.044 deg)
    # Known values: zero pose reads ZERO_TICK; a quarter turn is 1024 ticks; directions flip the sign.
    assert motors.ZERO_TICK == 2047
    np.testing.assert_array_equal(motors.rad_to_ticks(np.full(11, np.pi / 2)), np.full(11, 2047 + 1024))
    d = np.array([1, -1] * 5 + [1])
    np.testing.assert_array_equal(motors.rad_to_ticks(np.full(11, np.pi / 2), d), 2047 + 1024 * d)
    np.testing.assert_allclose(motors.ticks_to_rad(2047 + 1024 * d, d), np.full(11, np.pi / 2))
    with pytest.raises(ValueError, match=r"finite.*joint3"):
        motors.rad_to_ticks(np.array([0, 0, np.nan] + [0] * 8))
    with pytest.raises(ValueError, match=r"joint_directions must be 11 values of \+1 or -1"):
        motors.ticks_to_rad(ticks, [1] * 10)



# ---------------------------------------------------------------- normal operation


def test_connect_teaching_configures_motors_and_reads_state(rig):
    hand, scene, calib, make = rig
    q_true = np.linspace(0.1, 1.0, 11)
    _set_joint_angles(hand, calib, q_true)
    be = make()
    be.connect()
    try:
        assert be.is_connected and be.teaching
        assert set(hand.torque().values()) == {0}  # backdrivable
        assert set(hand.register("Operating_Mode").values()) == {5}  # current-based position
        assert set(hand.register("Current_Limit").values()) == {800}
        assert set(hand.register("Goal_Current").values()) == {300}
        assert set(hand.register("Goal_PWM").values()) == {800}
        assert set(hand.register("Return_Delay_Time").values()) == {0}
        assert hand.register("Homing_Offset") == {
            i: calib[n].homing_offset for n, i in zip(JOINT_NAMES, range(1, 12), strict=False)
        }
        assert not hand.writes_of("Goal_Position")

        pressed = press_cloud(REF, (1.0, 0.5), 1.2, 2.5, (0.2, 0.0))
        scene.clouds["index"] = pressed
        state = be.read_state()
        assert isinstance(state, HandState)
        assert np.abs(state.joints_rad - q_true).max() <= 0.5 * TWO_PI_TICK + 1e-9
        assert state.fixed_rgb.shape == (*DEFAULT_IMAGE_HW, 3)
        for f in FINGERS:
            tip = state.fingertips[f]
            truth = pressed if f == "index" else REF
            assert tip.healthy and tip.markers_mm.shape == (415, 3)
            assert np.nanmax(np.linalg.norm(tip.markers_mm - truth, axis=1)) < 0.05
            assert tip.images["left"].shape == (*DEFAULT_IMAGE_HW, 3) and tip.images["left"].dtype == np.uint8
        true = read_markers(pressed, REF)
        assert true.force_n > 0.5
        # 0.2 % and 0.05 mm published with exact calibration (docs/real_hand.md); 0.05 % and 0.04 mm measured.
        assert abs(state.fingertips["index"].force_n - true.force_n) < 0.006 * true.force_n
        assert np.linalg.norm(state.fingertips["index"].cop_mm - true.cop_mm) < 0.15
        assert state.fingertips["thumb"].force_n == pytest.approx(0.0, abs=1e-6)

        # Teaching: commands are not sent (the person moves the hand).
        be.command_joints(np.zeros(11))
        assert not hand.writes_of("Goal_Position")
    finally:
        be.disconnect()
    assert set(hand.torque().values()) == {0}
    assert not be.is_connected


def test_deployment_holds_pose_then_tracks_commands(rig):
    hand, scene, calib, make = rig
    q0 = np.full(11, 0.3)
    _set_joint_angles(hand, calib, q0)
    be = make(teaching=False)
    be.connect()
    try:
        assert set(hand.torque().values()) == {1}
        # Goal := present position was written before torque came on, so nothing jumped.
        first_torque_on = next(k for k, (_, n, v) in enumerate(hand.writes) if n == "Torque_Enable" and v == 1)
        goals = [(k, i, v) for k, (i, n, v) in enumerate(hand.writes) if n == "Goal_Position"]
        assert len(goals) >= 11 and all(k < first_torque_on for k, _, _ in goals[:11])
        present = motors.rad_to_ticks(q0)
        assert {i: v for _, i, v in goals[:11]} == {i: int(t) for i, t in zip(range(1, 12), present, strict=False)}
        assert np.abs(be.read_joints() - q0).max() <= TWO_PI_TICK

        lo, hi = be.joint_limits()
        target = np.clip(np.linspace(-0.2, 1.2, 11), lo, hi)
        be.command_joints(target)
        sent = dict(hand.writes_of("Goal_Position")[-11:])
        expected = motors.rad_to_ticks(target)
        assert [sent[i] for i in range(1, 12)] == list(expected)
        assert np.abs(be.read_joints() - target).max() <= 0.5 * TWO_PI_TICK + 1e-9

        # Out-of-range targets are clipped to the calibrated range within the URDF limits.
        be.command_joints(np.full(11, 10.0))
        np.testing.assert_allclose(be.read_joints(), hi, atol=TWO_PI_TICK)
        with pytest.raises(ValueError, match="11 values"):
            be.command_joints(np.zeros(5))

        be.set_teaching(True)
        assert set(hand.torque().values()) == {0}
    finally:
        be.disconnect()
    assert set(hand.torque().values()) == {0}


def test_joint_limits_are_calibrated_range_within_urdf(rig):
    hand, scene, calib, make = rig
    be = make()
    be.connect()
    try:
        lo, hi = be.joint_limits()
        rng_lo = (1000 - 2047) * TWO_PI_TICK  # range_min 1000 ticks -> -1.63 rad
        rng_hi = (3600 - 2047) * TWO_PI_TICK  # range_max 3600 ticks -> 2.38 rad
        np.testing.assert_allclose(lo, np.maximum(motors.URDF_LOWER_RAD, rng_lo))
        np.testing.assert_allclose(hi, np.minimum(motors.URDF_UPPER_RAD, rng_hi))
    finally:
        be.disconnect()


def test_side_by_side_device(rig, tmp_path):
    hand, scene, calib, make = rig
    cams = {k: v for k, v in make.__self__.config.cameras.items() if not k.startswith("middle")}
    h, w = PAPER_IMAGE_HW
    be = make(cameras={**cams, "middle_tactile": opencv_camera("9", (h, 2 * w))})  # one device, left|right
    be.connect()
    try:
        assert set(be.fingertips["middle"].cameras) == {"side_by_side"}
        scene.clouds["middle"] = press_cloud(REF, (0.0, 0.0), 1.0, 2.5)
        tip = be.read_state().fingertips["middle"]
        assert tip.healthy
        assert np.nanmax(np.linalg.norm(tip.markers_mm - scene.clouds["middle"], axis=1)) < 0.05
    finally:
        be.disconnect()


def test_motor_calibration_flow(rig, tmp_path, monkeypatch):
    """lerobot-calibrate flow: no file -> motors only; calibrate() -> LeRobot JSON written, motors homed."""
    import lerobot.motors.motors_bus as mb

    hand, scene, calib, make = rig
    (tmp_path / "gx11.json").unlink()
    rng = np.random.default_rng(3)
    for m in hand.motors.values():
        m.actual = int(rng.integers(500, 3500))
    be = make()
    be.connect()
    assert be.is_connected and not be.is_calibrated and not be.fingertips
    with pytest.raises(RealHandError, match="not calibrated.*lerobot-calibrate"):
        be.read_state()
    with pytest.raises(RealHandError, match="not calibrated"):
        be.set_teaching(False)
    at_zero = {i: m.actual for i, m in hand.motors.items()}
    sweep = iter(range(6))

    def enter_pressed():  # the person sweeps every joint +-300 ticks, then presses ENTER
        k = next(sweep)
        for i, m in hand.motors.items():
            m.actual = at_zero[i] + (300 if k % 2 else -300)
        return k >= 4

    monkeypatch.setattr(mb, "enter_pressed", enter_pressed)
    prompts = []
    be.calibrate(input_fn=prompts.append)
    assert "zero pose" in prompts[0]
    assert set(hand.torque().values()) == {0}
    saved = motors.load_motor_calibration(tmp_path / "gx11.json")
    for n, i in zip(JOINT_NAMES, range(1, 12), strict=False):
        assert saved[n].homing_offset == 2047 - at_zero[i]  # zero pose reads ZERO_TICK
        assert (saved[n].range_min, saved[n].range_max) == (2047 - 300, 2047 + 300)
        assert hand.motors[i].get("Homing_Offset") == saved[n].homing_offset
    assert be.bus.is_calibrated  # LeRobot's check: file == motor registers
    be.disconnect()


# ---------------------------------------------------------------- bad input


def test_missing_motor_id(rig, tmp_path):
    hand, scene, calib, make = rig
    del hand.motors[11]
    be = make()
    with pytest.raises(
        RealHandError,
        match=r"(?s)motor check failed; not answering: \['joint11 \(ID 11\)'\].*Missing motor IDs:\s*- 11",
    ):
        be.connect()
    assert not be.is_connected
    assert set(hand.torque().values()) == {0}


def test_wrong_baud_rate_finds_no_motor(rig):
    hand, scene, calib, make = rig
    with pytest.raises(RealHandError, match=r"not answering: \['joint1 \(ID 1\)', 'joint2 \(ID 2\)'"):
        make(baudrate=57_600).connect()
    assert set(hand.torque().values()) == {0}


def test_wrong_port_names_it(tmp_path):
    cfg = RealBackendConfig(port="/dev/does-not-exist-gx11", calibration_fpath=str(tmp_path / "gx11.json"))
    be = RealHandBackend(cfg)
    with pytest.raises(RealHandError, match=r"cannot open the Dynamixel port '/dev/does-not-exist-gx11'"):
        be.connect()
    assert not be.is_connected


def test_camera_that_stops_delivering(rig):
    hand, scene, calib, make = rig
    be = make(teaching=False, max_missed_frames=3)
    be.connect()
    try:
        assert set(hand.torque().values()) == {1}
        scene.dead.add("thumb.right")
        for _ in range(2):  # short dropout: reported, not fatal
            st = be.read_state()
            assert not st.fingertips["thumb"].healthy and st.fingertips["index"].healthy
            assert not np.isfinite(st.fingertips["thumb"].markers_mm).any()
        with pytest.raises(RealHandError, match=r"thumb BioTip 'biotip-thumb' right camera .*3 frames in a row"):
            be.read_state()
        assert set(hand.torque().values()) == {0}
    finally:
        be.disconnect()


def test_dead_camera_at_connect(rig):
    hand, scene, calib, make = rig
    scene.dead.add("middle.left")
    be = make(teaching=False)
    with pytest.raises(RealHandError, match=r"middle BioTip 'biotip-middle'.*left camera.*no frame"):
        be.connect()
    assert set(hand.torque().values()) == {0} and not be.is_connected


def test_camera_at_another_resolution_than_its_calibration(rig):
    hand, scene, calib, make = rig
    scene.resized["index.left"] = (240, 320)
    with pytest.raises(
        RealHandError,
        match=r"index BioTip 'biotip-index': cannot tare: .*left image is 320x240 px "
        r"but the stereo calibration is for 640x480",
    ):
        make(teaching=False).connect()
    assert set(hand.torque().values()) == {0}


def test_stereo_calibration_of_another_sensor(rig, tmp_path):
    hand, scene, calib, make = rig
    other = StereoCalibration.from_rig(RIG, PAPER_IMAGE_HW, sensor_id="biotip-spare-3")
    other.save(tmp_path / "biotip" / "biotip-index.json")
    be = make(teaching=False)
    with pytest.raises(StereoCalibrationError, match=r"is for sensor 'biotip-spare-3'.*configured as 'biotip-index'"):
        be.connect()
    assert set(hand.torque().values()) == {0} and not be.is_connected


def test_stereo_calibration_that_does_not_fit_the_cameras(rig, tmp_path):
    hand, scene, calib, make = rig
    wrong = StereoCalibration.from_rig(
        StereoRig(baseline_mm=4.0, camera_z_mm=-6.0), PAPER_IMAGE_HW, sensor_id="biotip-thumb"
    )
    wrong.save(tmp_path / "biotip" / "biotip-thumb.json")
    be = make()
    with pytest.raises(RealHandError, match=r"thumb BioTip 'biotip-thumb': cannot tare.*found only"):
        be.connect()
    assert set(hand.torque().values()) == {0}


def test_corrupted_calibration_files(rig, tmp_path):
    hand, scene, calib, make = rig
    path = tmp_path / "gx11.json"
    good = path.read_text()
    path.write_text(good[:40])
    with pytest.raises(motors.MotorCalibrationError, match=r"gx11.json.*corrupted"):
        make().connect()
    path.write_text(good.replace('"id": 5', '"id": 15'))
    with pytest.raises(motors.MotorCalibrationError, match=r"joint5 has ID 15, the config says 5"):
        make().connect()
    assert set(hand.torque().values()) == {0}
    path.write_text(good)
    stereo = tmp_path / "biotip" / "biotip-middle.json"
    stereo.write_text(stereo.read_text().replace("0.0", "0.5", 1))
    with pytest.raises(StereoCalibrationError, match="biotip-middle.json.*checksum"):
        make(teaching=False).connect()
    assert set(hand.torque().values()) == {0}


def test_bus_failure_mid_run_switches_torque_off(rig):
    hand, scene, calib, make = rig
    be = make(teaching=False)
    be.connect()
    try:
        assert set(hand.torque().values()) == {1}
        hand.silent_instructions = {INST_SYNC_READ}  # reads time out, writes still reach the motors
        with pytest.raises(
            RealHandError, match=r"reading joint positions failed on '/dev/fake-gx11'.*torque switched off"
        ):
            be.read_state()
        assert set(hand.torque().values()) == {0} and be.teaching
    finally:
        hand.silent_instructions = set()
        be.disconnect()


def test_cable_pulled_gives_a_clear_error(rig):
    hand, scene, calib, make = rig
    be = make(teaching=False)
    be.connect()
    try:
        hand.fail_after_packets = 0  # nothing answers any more (torque cannot be switched off either)
        with pytest.raises(RealHandError, match=r"reading joint positions failed on '/dev/fake-gx11'"):
            be.read_joints()
    finally:
        be.disconnect()  # must not hang or raise on a dead bus
    assert not be.is_connected


def test_config_validation_names_bad_values():
    with pytest.raises(ValueError, match=r"baudrate 115201 .*allowed"):
        RealBackendConfig(baudrate=115201).validate()
    with pytest.raises(ValueError, match="motor_ids must list 11"):
        RealBackendConfig(motor_ids=(1, 2, 3)).validate()
    with pytest.raises(ValueError, match="distinct"):
        RealBackendConfig(motor_ids=(1,) * 11).validate()
    cams = default_cameras()
    with pytest.raises(ValueError, match=r"'thumb_tactile_left' and 'thumb_tactile_right' .*or 'thumb_tactile'"):
        RealBackendConfig(cameras={**cams, "thumb_tactile": opencv_camera("9")}).validate()
    with pytest.raises(ValueError, match=r"'index_tactile_left' and 'index_tactile_right'"):
        RealBackendConfig(cameras={k: v for k, v in cams.items() if k != "index_tactile_right"}).validate()
    with pytest.raises(ValueError, match=r"unknown keys \['pinky_tactile_left'\]; allowed: \['fixed_rgb'"):
        RealBackendConfig(cameras={**cams, "pinky_tactile_left": opencv_camera("1")}).validate()
    with pytest.raises(ValueError, match=r"real.cameras\['fixed_rgb'\].fps must be set"):
        RealBackendConfig(
            cameras={**cams, "fixed_rgb": OpenCVCameraConfig(index_or_path=0, width=640, height=480)}
        ).validate()
    with pytest.raises(ValueError, match="sensor_ids must differ"):
        RealBackendConfig(sensor_ids={"thumb": "a", "index": "a", "middle": "b"}).validate()
    with pytest.raises(ValueError, match="goal_current_ma"):
        RealBackendConfig(motor_settings=ServoSettings(goal_current_ma=900)).validate()


def test_config_is_draccus_serialisable():
    import draccus

    cams = {**default_cameras(), "thumb_tactile_left": opencv_camera("/dev/video4")}
    cfg = RealBackendConfig(cameras=cams, teaching=False)
    assert draccus.decode(RealBackendConfig, draccus.encode(cfg)) == cfg
