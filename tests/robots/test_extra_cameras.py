"""Cameras compose as on LeRobot's own robots: --robot.cameras takes any registered LeRobot CameraConfig as an
extra view (recorded, not read by the policy), and the fixed camera can be the paper's RealSense D435i. LeRobot's
own camera configs, no hardware: the one camera that is read is a stand-in for a device."""

from __future__ import annotations

import draccus
import numpy as np
import pytest
from lerobot.cameras.opencv.configuration_opencv import OpenCVCameraConfig
from lerobot.cameras.realsense.configuration_realsense import RealSenseCameraConfig
from lerobot.utils.feature_utils import hw_to_dataset_features

from lerobot_dextac.robots.gex_dextac import sim_backend
from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

HW = (24, 32)
WRIST = "{wrist: {type: opencv, index_or_path: /dev/video8, width: 64, height: 48, fps: 30}}"


def test_extra_views_and_a_realsense_fixed_camera_parse_as_lerobot_camera_configs():
    cfg = draccus.parse(
        GexDextacConfig,
        args=[
            f"--cameras={WRIST}",
            "--backend=real",
            "--real.cameras={fixed_rgb: {type: intelrealsense, serial_number_or_name: "
            "'123', width: 640, height: 480, fps: 30}, thumb_tactile_left: "
            "{type: opencv, index_or_path: 1, width: 640, height: 480, fps: 30}, "
            "thumb_tactile_right: {type: opencv, index_or_path: 2, width: 640, "
            "height: 480, fps: 30}, index_tactile: {type: opencv, index_or_path: 3, "
            "width: 1280, height: 480, fps: 30}, middle_tactile: {type: opencv, "
            "index_or_path: 4, width: 1280, height: 480, fps: 30}}",
        ],
    )
    assert isinstance(cfg.cameras["wrist"], OpenCVCameraConfig)
    assert isinstance(cfg.real.cameras["fixed_rgb"], RealSenseCameraConfig)
    assert cfg.real.cameras["fixed_rgb"].serial_number_or_name == "123"
    # The robot builds its cameras unconnected (a RealSense object needs pyrealsense2: LeRobot's
    # intelrealsense extra); with the simulated hand the extra view is the only device.
    robot = GexDextac(draccus.parse(GexDextacConfig, args=[f"--cameras={WRIST}"]))
    assert robot.observation_features["wrist"] == (48, 64, 3)
    assert set(robot.cameras) == {"wrist"}
    feats = hw_to_dataset_features(robot.observation_features, "observation", use_video=True)
    assert feats["observation.images.wrist"]["shape"] == (48, 64, 3)


def test_bad_camera_settings_are_named():
    with pytest.raises(ValueError, match=r"cameras\['fixed_rgb'\]: 'fixed_rgb' is one of the hand's own cameras"):
        GexDextacConfig(cameras={"fixed_rgb": OpenCVCameraConfig(index_or_path=0, width=64, height=48, fps=30)})
    with pytest.raises(ValueError, match="'fps' is required"):  # LeRobot's own RobotConfig check
        GexDextacConfig(cameras={"wrist": OpenCVCameraConfig(index_or_path=0, width=64, height=48)})
    with pytest.raises(ValueError, match=r"unknown keys \['palm'\].*put extra views in --robot.cameras"):
        from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig, default_cameras

        RealHandConfig(
            cameras={**default_cameras(), "palm": OpenCVCameraConfig(index_or_path=9, width=64, height=48, fps=30)}
        ).validate()


class FakeCamera:
    """What LeRobot's Camera gives the robot: connect, async_read, disconnect."""

    def __init__(self, fail_after: int | None = None):
        self.is_connected, self.reads, self.fail_after = False, 0, fail_after

    def connect(self):
        self.is_connected = True

    def async_read(self, timeout_ms: float = 200):
        if self.fail_after is not None and self.reads >= self.fail_after:
            raise TimeoutError("no frame in 200 ms")
        self.reads += 1
        return np.full((48, 64, 3), self.reads, np.uint8)

    def disconnect(self):
        self.is_connected = False


def _robot(world_id, camera, monkeypatch):
    import lerobot.cameras.utils as camera_utils

    monkeypatch.setattr(camera_utils, "make_cameras_from_configs", lambda configs: {"wrist": camera})
    cfg = draccus.parse(
        GexDextacConfig,
        args=[
            f"--cameras={WRIST}",
            f"--world_id={world_id}",
            "--mode=deployment",
            f"--fixed_camera_hw=[{HW[0]},{HW[1]}]",
            f"--tactile_hw=[{HW[0]},{HW[1]}]",
        ],
    )
    robot = GexDextac(cfg)
    robot.connect()
    return robot


def test_the_sim_hand_records_an_extra_view_and_closes_it(monkeypatch):
    camera = FakeCamera()
    robot = _robot("t-extra-view", camera, monkeypatch)
    try:
        assert camera.is_connected
        obs = robot.get_observation()
        assert obs["wrist"].shape == (48, 64, 3) and int(obs["wrist"][0, 0, 0]) == 1
        assert set(obs) == set(robot.observation_features)
    finally:
        robot.disconnect()
    assert not camera.is_connected


def test_a_dead_extra_camera_stops_the_hand_torque_off(monkeypatch):
    robot = _robot("t-extra-dead", FakeCamera(fail_after=1), monkeypatch)
    try:
        robot.get_observation()
        assert not robot.backend.sim.teaching
        with pytest.raises(
            sim_backend.SensorFault, match="extra camera 'wrist' delivered no frame: no frame in 200 ms"
        ):
            robot.get_observation()
        assert robot.backend.sim.teaching, "motors must be left torque-off"
    finally:
        robot.disconnect()
