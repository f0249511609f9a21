"""Stand-ins for the real GX11 rig: the fake Dynamixel bus (fake_dynamixel.py) and LeRobot-Camera-like
tactile and fixed cameras that render known marker clouds through known stereo cameras."""

from __future__ import annotations

import dataclasses

import numpy as np
from fake_dynamixel import FakeDynamixelHand, attach_fake_port

from lerobot_dextac.features import FINGERS, FIXED_CAMERA, JOINT_NAMES, PAPER_IMAGE_HW
from lerobot_dextac.robots.gex_dextac import motors
from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig, default_cameras, opencv_camera
from lerobot_dextac.robots.gex_dextac.real_backend import RealBackendConfig, RealHandBackend
from lerobot_dextac.tactile.biotip import dome_markers
from lerobot_dextac.tactile.render import StereoRig, render_stereo
from lerobot_dextac.tactile.stereo import StereoCalibration

REF = dome_markers()
RIG = StereoRig.default()


class Scene:
    """Known marker clouds of the three gels; cameras render them."""

    def __init__(self):
        self.clouds = {f: REF.copy() for f in FINGERS}
        self.dead: set[str] = set()  # camera keys that stopped delivering
        self.resized: dict[str, tuple[int, int]] = {}  # camera keys delivering another size (H, W)
        self.gray: set[str] = set()  # camera keys delivering a single-channel HxW frame


class RenderedCamera:
    """LeRobot Camera duck type serving rendered images (RGB, HxWx3 uint8)."""

    def __init__(self, key, cfg, scene, finger=None, side=None):
        self.key, self.config, self.scene, self.finger, self.side = key, cfg, scene, finger, side
        self.is_connected = False

    def connect(self, warmup=True):
        self.is_connected = True

    def async_read(self, timeout_ms=200):
        if self.key in self.scene.dead:
            raise TimeoutError(f"Timed out waiting for frame from camera {self.key} after {timeout_ms} ms")
        if self.finger is None:
            img = np.full((480, 640, 3), 90, np.uint8)
        else:
            hw = self.scene.resized.get(self.key, PAPER_IMAGE_HW)
            left, right = render_stereo(self.scene.clouds[self.finger], RIG, hw)
            img = np.concatenate([left, right], axis=1) if self.side == "side_by_side" else (
                left if self.side == "left" else right)
        return img[..., 0] if self.key in self.scene.gray else img

    def disconnect(self):
        self.is_connected = False


def write_calibrations(cal_dir, config, hand):
    """Motor calibration as lerobot-calibrate would have written it, and exact stereo calibrations."""
    from lerobot.motors import MotorCalibration

    calib = {
        name: MotorCalibration(id=i, drive_mode=0, homing_offset=-300 + 50 * i, range_min=1000, range_max=3600)
        for name, i in zip(JOINT_NAMES, config.motor_ids, strict=False)
    }
    motors.save_motor_calibration(calib, config.motor_calibration_path())
    for f in FINGERS:
        StereoCalibration.from_rig(RIG, PAPER_IMAGE_HW, sensor_id=config.sensor_ids[f]).save(
            config.stereo_calibration_path(f)
        )
    return calib


class Rig:
    """One fake GX11 with BioTip cameras; ``bus_factory`` / ``make_cameras`` plug into RealHandBackend."""

    def __init__(self, cal_dir):
        self.hand = FakeDynamixelHand()
        self.scene = Scene()
        cams = {**default_cameras(), FIXED_CAMERA: opencv_camera("7")}
        self.config = RealBackendConfig(
            port="/dev/fake-gx11", calibration_fpath=str(cal_dir / "gx11.json"), cameras=cams
        )
        self.calib = write_calibrations(cal_dir, self.config, self.hand)

    def bus_factory(self, cfg):
        bus = motors.make_bus(cfg.port, cfg.motor_ids)
        attach_fake_port(bus, self.hand)
        return bus

    def make_cameras(self, config):
        """Stands in for ``real_backend.make_hand_cameras``: rendered cameras keyed like ``config.cameras``."""
        cams = {}
        for key, cfg in config.cameras.items():
            if key == FIXED_CAMERA:
                cams[key] = RenderedCamera("fixed", cfg, self.scene)
                continue
            finger, rest = key.split("_", 1)  # <finger>_tactile_<side>, or <finger>_tactile (side by side)
            side = rest.rsplit("_", 1)[1] if rest.count("_") else "side_by_side"
            cams[key] = RenderedCamera(f"{finger}.{side}", cfg, self.scene, finger, side)
        return cams

    def config_for_robot(self) -> RealHandConfig:
        """The rig's wiring as ``GexDextacConfig.real`` (what --robot.real.* sets)."""
        return RealHandConfig(**{f.name: getattr(self.config, f.name) for f in dataclasses.fields(RealHandConfig)})

    def make(self, **overrides) -> RealHandBackend:
        cfg = RealBackendConfig(**{**self.config.__dict__, **overrides})
        return RealHandBackend(cfg, bus_factory=self.bus_factory, cameras=self.make_cameras(cfg))

    def set_joint_angles(self, q):
        set_joint_angles(self.hand, self.calib, q)


def set_joint_angles(hand, calib, q):
    """Place the fake motors (raw encoder) where the given joint angles are (homing included)."""
    present = motors.rad_to_ticks(q)
    for name, i, t in zip(JOINT_NAMES, range(1, 12), present, strict=False):
        hand.motors[i].actual = int(t) - calib[name].homing_offset
