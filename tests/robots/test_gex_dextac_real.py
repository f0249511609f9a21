"""The gex_dextac robot over the real backend, end to end, and under faults.

LeRobot's DynamixelMotorsBus and the Dynamixel SDK run unchanged over the byte-level fake bus
(fake_dynamixel.py); the fingertip cameras render known marker clouds (real_rig.py). Each fault ends in
the state the README's "Faults and what happens" table documents: torque off where the hand could hurt
someone or itself, and a message naming the part and what to do.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from real_rig import REF

from lerobot_dextac.features import ACTION_KEYS, FINGERS, FIXED_CAMERA, JOINT_KEYS
from lerobot_dextac.robots.gex_dextac import real_backend, sim_backend
from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
from lerobot_dextac.robots.gex_dextac.real_backend import RealHandError
from lerobot_dextac.tactile.synthetic import press_cloud

HW = (24, 32)
pytestmark = pytest.mark.timeout(120)


@pytest.fixture
def robot_on(real_rig, tmp_path, monkeypatch):
    """make(mode, **cfg) -> a connected GexDextac(backend='real') on the fake rig (disconnected after)."""
    from lerobot.robots import make_robot_from_config

    monkeypatch.setattr(real_backend, "_default_bus_factory", real_rig.bus_factory)
    monkeypatch.setattr(real_backend, "make_hand_cameras", real_rig.make_cameras)
    made = []

    def make(mode="deployment", connect=True, **kw):
        cfg = GexDextacConfig(
            backend="real",
            mode=mode,
            id="gx11",
            calibration_dir=tmp_path,
            world_id=f"real-{len(made)}",
            real=real_rig.config_for_robot(),
            tactile_hw=HW,
            fixed_camera_hw=HW,
            **kw,
        )
        robot = make_robot_from_config(cfg)
        made.append(robot)
        if connect:
            robot.connect()
        return robot

    yield make
    for robot in made:
        robot.disconnect()


def _torque(rig) -> set[int]:
    return set(rig.hand.torque().values())


def _action(q, force_n=1.0):
    a = {k: float(v) for k, v in zip(JOINT_KEYS, q, strict=True)}
    for f in FINGERS:
        a.update({f"{f}.force_n": force_n, f"{f}.cop_x_mm": 0.0, f"{f}.cop_y_mm": 0.0})
    return {k: a[k] for k in ACTION_KEYS}


def test_cameras_are_lerobot_camera_objects_like_any_robots(real_rig, robot_on):
    """robot.cameras holds the seven cameras before connect (lerobot-record sizes its image writers from
    it, as for any robot); connect opens those same objects."""
    robot = robot_on(connect=False)
    assert set(robot.cameras) == set(robot.config.real.cameras) and len(robot.cameras) == 7
    assert not any(c.is_connected for c in robot.cameras.values())
    robot.connect()
    assert all(c.is_connected for c in robot.cameras.values())
    assert robot.backend.fixed_camera is robot.cameras["fixed_rgb"]
    assert robot.backend.fingertips["index"].cameras["left"] is robot.cameras["index_tactile_left"]


def test_teaching_then_deployment_end_to_end(real_rig, robot_on):
    from lerobot.teleoperators import make_teleoperator_from_config

    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig

    q_taught = np.linspace(0.05, 0.5, 11)
    real_rig.set_joint_angles(q_taught)
    robot = robot_on("teaching")  # tares the BioTips: the gels are untouched now
    real_rig.scene.clouds["thumb"] = press_cloud(REF, (0.5, -0.3), 1.0, 2.5)
    teleop = make_teleoperator_from_config(GexKinestheticConfig(world_id=robot.config.world_id))
    teleop.connect()
    try:
        assert _torque(real_rig) == {0}  # backdrivable: the person moves the hand
        obs, act = robot.get_observation(), teleop.get_action()
        np.testing.assert_allclose([obs[k] for k in JOINT_KEYS], q_taught, atol=2e-3)  # a tick is 1.5e-3 rad
        assert obs["thumb.force_n"] > 0.2 and obs["index.force_n"] < 0.05
        assert act["thumb.force_n"] == pytest.approx(obs["thumb.force_n"], rel=0.05)
        assert obs["thumb_tactile_left"].shape == (*HW, 3)
        before = len(real_rig.hand.writes_of("Goal_Position"))
        robot.send_action(act)  # teaching: validated, nothing commanded
        assert len(real_rig.hand.writes_of("Goal_Position")) == before and _torque(real_rig) == {0}
    finally:
        teleop.disconnect()
        robot.disconnect()
    assert _torque(real_rig) == {0}

    robot = robot_on("deployment")
    assert _torque(real_rig) == {1}
    obs = robot.get_observation()
    q0 = np.array([obs[k] for k in JOINT_KEYS])
    goal = q0 + 0.05
    sent = robot.send_action(_action(goal, force_n=obs["thumb.force_n"]))
    assert robot.last_controller_step is not None
    q_read = robot.backend.read_joints()
    np.testing.assert_allclose(q_read, robot.last_controller_step.q_target, atol=2e-3)  # the fake motors obey
    assert np.abs(np.array([sent[k] for k in JOINT_KEYS]) - q0).max() <= robot.config.max_joint_step_rad + 1e-9
    robot.disconnect()
    assert _torque(real_rig) == {0}


def test_first_connect_without_calibration_calibrates_then_observes(real_rig, robot_on, tmp_path, monkeypatch):
    """lerobot-record with no calibration file: connect() calibrates, then opens the cameras."""
    import lerobot.motors.motors_bus as mb

    (tmp_path / "gx11.json").unlink()
    sweep = iter(range(6))
    at_zero = {i: m.actual for i, m in real_rig.hand.motors.items()}

    def enter_pressed():
        k = next(sweep)
        for i, m in real_rig.hand.motors.items():
            m.actual = at_zero[i] + (300 if k % 2 else -300)
        return k >= 4

    monkeypatch.setattr(mb, "enter_pressed", enter_pressed)
    calibrate = real_backend.RealHandBackend.calibrate
    monkeypatch.setattr(real_backend.RealHandBackend, "calibrate", lambda self: calibrate(self, input_fn=lambda *a: ""))
    robot = robot_on("deployment")
    assert (tmp_path / "gx11.json").is_file() and robot.is_calibrated and _torque(real_rig) == {1}
    obs = robot.get_observation()  # before: "no reading" (cameras never opened)
    assert obs["middle_tactile_right"].shape == (*HW, 3) and np.isfinite(obs["middle.force_n"])


def test_dropped_tactile_frames_are_ridden_out_then_a_fault(real_rig, robot_on):
    robot = robot_on()  # the backend declares a camera dead after 15 missed frames (max_missed_frames)
    good = robot.get_observation()
    real_rig.scene.dead.add("thumb.left")
    held = robot.get_observation()  # one frame lost: the last good reading, torque stays on
    assert held["thumb.force_n"] == good["thumb.force_n"] and _torque(real_rig) == {1}
    real_rig.scene.dead.clear()
    robot.get_observation()
    real_rig.scene.dead.add("thumb.left")
    for _ in range(14):
        robot.get_observation()
    assert _torque(real_rig) == {1}
    with pytest.raises(RealHandError, match=r"thumb BioTip 'biotip-thumb' left camera .*15 frames in a row missed"):
        robot.get_observation()
    assert _torque(real_rig) == {0}


def test_fixed_camera_that_stops(real_rig, robot_on):
    robot = robot_on()
    robot.get_observation()
    real_rig.scene.dead.add("fixed")
    for _ in range(14):  # its last good image is repeated
        assert robot.get_observation()[FIXED_CAMERA].shape == (*HW, 3) and _torque(real_rig) == {1}
    with pytest.raises(RealHandError, match=r"fixed camera .*15 frames in a row missed.*Torque switched off"):
        robot.get_observation()
    assert _torque(real_rig) == {0}


def test_wrong_shape_images_count_as_missed_frames(real_rig, robot_on):
    robot = robot_on()
    robot.get_observation()
    real_rig.scene.gray.add("index.right")
    with pytest.raises(RealHandError, match=r"index BioTip .*right camera .*not an HxWx3 image.*15 frames in a row"):
        for _ in range(16):
            robot.get_observation()
    assert _torque(real_rig) == {0}


def test_nan_force_is_held_then_a_sensor_fault(real_rig, robot_on, monkeypatch):
    robot = robot_on(max_held_sensor_frames=2)
    good = robot.get_observation()
    tracker = robot.backend.fingertips["middle"].tracker
    real_process = tracker.process

    def nan_force(left, right):
        frame = real_process(left, right)
        return SimpleNamespace(markers_mm=frame.markers_mm, force_n=float("nan"), cop_mm=frame.cop_mm, healthy=True)

    monkeypatch.setattr(tracker, "process", nan_force)
    for _ in range(2):
        assert robot.get_observation()["middle.force_n"] == good["middle.force_n"]
    with pytest.raises(
        sim_backend.SensorFault, match=r"middle fingertip failed: non-finite force/CoP .*3 frames in a row"
    ):
        robot.get_observation()
    assert _torque(real_rig) == {0}


def test_motor_that_stops_answering_is_named(real_rig, robot_on):
    robot = robot_on()
    robot.get_observation()
    real_rig.hand.silent_ids = {5}
    with pytest.raises(
        RealHandError,
        match=r"not answering: \['joint5 \(ID 5\)'\].*torque could NOT be switched off on "
        r"\['joint5'\].*cut the hand's power",
    ):
        robot.get_observation()
    torque = real_rig.hand.torque()
    assert {i: v for i, v in torque.items() if i != 5} == {i: 0 for i in torque if i != 5}  # the others are off


def test_corrupt_reply_is_retried_and_persistent_corruption_is_a_fault(real_rig, robot_on):
    robot = robot_on()
    real_rig.hand.corrupt_replies = 1  # noise on one status packet: retried, nothing happens
    obs = robot.get_observation()
    assert np.isfinite(obs["thumb.force_n"]) and _torque(real_rig) == {1}
    real_rig.hand.corrupt_replies = 10**6  # a broken line: every reply corrupt, torque off cannot be confirmed
    with pytest.raises(
        RealHandError,
        match=r"reading joint positions failed.*Incorrect status packet.*torque could NOT "
        r"be switched off.*cut the hand's power",
    ):
        robot.get_observation()
    real_rig.hand.corrupt_replies = 0
    robot.disconnect()
    assert _torque(real_rig) == {0}  # the line is back: disconnect switched everything off


def test_hardware_error_status_names_the_motor(real_rig, robot_on):
    robot = robot_on()
    robot.get_observation()
    real_rig.hand.motors[6].hardware_error = 0x20 | 0x04
    with pytest.raises(RealHandError, match=r"hardware error: joint6 \(ID 6\): overheating, overload.*power-cycle"):
        robot.get_observation()
    assert _torque(real_rig) == {0}


def test_usb_adapter_unplugged_mid_episode(real_rig, robot_on):
    robot = robot_on()
    obs = robot.get_observation()
    robot.send_action(_action([obs[k] for k in JOINT_KEYS]))
    real_rig.hand.unplugged = True
    with pytest.raises(
        RealHandError,
        match=r"serial adapter stopped responding .*unplugged.*torque could NOT be "
        r"switched off.*cut the hand's power",
    ):
        robot.get_observation()
    real_rig.hand.unplugged = False
    robot.disconnect()  # does not hang or raise on a dead bus
    assert not robot.is_connected


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), 1e9, -1e9])
def test_adversarial_actions_never_reach_the_motors(real_rig, robot_on, bad):
    robot = robot_on()
    obs = robot.get_observation()
    q0 = np.array([obs[k] for k in JOINT_KEYS])
    before = len(real_rig.hand.writes_of("Goal_Position"))
    act = _action(q0)
    act[JOINT_KEYS[3]] = bad
    if np.isfinite(bad):
        sent = robot.send_action(act)  # huge: clipped to one step from the measured joint
        assert abs(sent[JOINT_KEYS[3]] - q0[3]) <= robot.config.max_joint_step_rad + 1e-9
        ticks = real_rig.hand.writes_of("Goal_Position")[before:]
        assert ticks and _torque(real_rig) == {1}
    else:
        with pytest.raises(ValueError, match=r"non-finite values for \['" + JOINT_KEYS[3]):
            robot.send_action(act)
        assert len(real_rig.hand.writes_of("Goal_Position")) == before
    with pytest.raises(ValueError, match="missing"):
        robot.send_action({k: 0.0 for k in ACTION_KEYS[:-1]})
