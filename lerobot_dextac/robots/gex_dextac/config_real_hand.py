"""Settings of the real GX11 hand and its BioTip cameras: ``--robot.real.*`` on every LeRobot CLI
(``GexDextacConfig.real``), or the ``real:`` block of ``configs/robot/real.yaml``.

Cameras are LeRobot ``CameraConfig``s keyed like the dataset's images: ``fixed_rgb`` and, per finger,
``<finger>_tactile_left`` + ``<finger>_tactile_right`` (a stereo pair of devices) or ``<finger>_tactile``
(one side-by-side device whose frame is left|right). For example::

    --robot.real.cameras='{fixed_rgb: {type: opencv, index_or_path: /dev/video0, width: 640, height: 480, fps: 30},
                           thumb_tactile_left: {type: opencv, index_or_path: /dev/video2, width: 640, ...}, ...}'

Any registered LeRobot ``CameraConfig`` fits a key: the paper's fixed camera, a RealSense D435i, is
``fixed_rgb: {type: intelrealsense, serial_number_or_name: ..., width: 640, height: 480, fps: 30}``. Views
beyond these seven go in ``--robot.cameras`` (stored, not read by the policy).

Validation needs no hardware; nothing here opens a device.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from lerobot.cameras.configs import CameraConfig
from lerobot.cameras.opencv.configuration_opencv import OpenCVCameraConfig  # registers type "opencv"
from lerobot.cameras.realsense.configuration_realsense import (  # noqa: F401  registers "intelrealsense"
    RealSenseCameraConfig,  # the paper's fixed camera is a RealSense D435i
)

from lerobot_dextac.features import FINGERS, FIXED_CAMERA, PAPER_IMAGE_HW, STEREO_SIDES, tactile_camera

CAPTURE_FPS = 30


def side_by_side_camera(finger: str) -> str:
    """Key of a fingertip's one side-by-side stereo device, e.g. ``thumb_tactile``."""
    return f"{finger}_tactile"


def opencv_camera(
    device: str | int, hw: tuple[int, int] = PAPER_IMAGE_HW, fps: int = CAPTURE_FPS
) -> OpenCVCameraConfig:
    """LeRobot OpenCV camera config for a device path (``/dev/video2``) or index (``2`` or ``"2"``)."""
    dev = str(device)
    return OpenCVCameraConfig(
        index_or_path=int(dev) if dev.isdigit() else Path(dev), fps=fps, width=hw[1], height=hw[0], warmup_s=1
    )


def default_cameras() -> dict[str, CameraConfig]:
    """Fixed camera /dev/video0; finger k's stereo pair at device indices 1+2k, 2+2k; 640x480 at 30 Hz."""
    cams: dict[str, CameraConfig] = {FIXED_CAMERA: opencv_camera("/dev/video0")}
    for k, finger in enumerate(FINGERS):
        for j, side in enumerate(STEREO_SIDES):
            cams[tactile_camera(finger, side)] = opencv_camera(1 + 2 * k + j)
    return cams


def allowed_camera_keys() -> list[str]:
    keys = [FIXED_CAMERA]
    for finger in FINGERS:
        keys += [tactile_camera(finger, s) for s in STEREO_SIDES] + [side_by_side_camera(finger)]
    return keys


@dataclass
class RealHandConfig:
    """The hardware a GX11 + BioTip rig is wired with."""

    port: str = "/dev/ttyUSB0"  # U2D2 serial port of the Dynamixel bus (`lerobot-find-port`)
    baudrate: int = 1_000_000  # bus rate; one of Dynamixel's (LeRobot's AVAILABLE_BAUDRATES)
    # Dynamixel ID per joint, GX11 order (thumb joint1-3, index joint4-7, middle joint8-11).
    motor_ids: tuple[int, ...] = tuple(range(1, 12))
    # +1 / -1 per joint: sign between motor ticks and the URDF joint angle (horn orientation).
    joint_directions: tuple[float, ...] = (1.0,) * 11
    # fixed_rgb (omit it: no fixed camera) and the six tactile cameras; see the module docstring.
    cameras: dict[str, CameraConfig] = field(default_factory=default_cameras)
    # finger -> id of the physical BioTip; its stereo calibration is <biotip_calibration_dir>/<id>.json.
    sensor_ids: dict[str, str] = field(default_factory=lambda: {f: f"biotip-{f}" for f in FINGERS})
    # Folder of the stereo calibrations; None: "biotip/" beside the robot's motor calibration file.
    biotip_calibration_dir: str | None = None
    # finger -> stereo calibration file, for a sensor whose file lives elsewhere (overrides the folder).
    biotip_calibration_files: dict[str, str] = field(default_factory=dict)
    camera_timeout_ms: float = 200.0  # wait per frame before counting it as missed
    max_missed_frames: int = 15  # consecutive missed frames (0.5 s at 30 Hz) before a camera is declared dead
    min_valid_fraction: float = 0.5  # fewer tracked markers than this fraction: sensor unhealthy
    bus_retries: int = 2  # a lost or CRC-corrupt reply is retried this often before it counts as a fault
    # Read Hardware_Error_Status every control step: LeRobot's sync read drops the status packets' alert
    # bit, so an overloaded or overheated motor (which switches itself off) is seen only this way.
    check_hardware_errors: bool = True

    def fingertip_cameras(self, finger: str) -> dict[str, str]:
        """{"left": name, "right": name} or {"side_by_side": name}: one fingertip's keys in ``cameras``."""
        if side_by_side_camera(finger) in self.cameras:
            return {"side_by_side": side_by_side_camera(finger)}
        return {side: tactile_camera(finger, side) for side in STEREO_SIDES}

    def validate(self) -> None:
        """ValueError naming the bad value and what is allowed."""
        from lerobot.motors.dynamixel.tables import AVAILABLE_BAUDRATES

        from lerobot_dextac.robots.gex_dextac import motors

        motors.check_motor_ids(self.motor_ids)
        motors.check_directions(self.joint_directions)
        if self.baudrate not in AVAILABLE_BAUDRATES:
            raise ValueError(f"baudrate {self.baudrate} is not a Dynamixel baud rate; allowed: {AVAILABLE_BAUDRATES}")
        unknown = sorted(set(self.cameras) - set(allowed_camera_keys()))
        if unknown:
            raise ValueError(f"real.cameras has unknown keys {unknown}; allowed: {allowed_camera_keys()} (the hand's "
                             "own cameras); put extra views in --robot.cameras")
        for key, cam in self.cameras.items():
            if not isinstance(cam, CameraConfig):
                raise ValueError(
                    f"real.cameras[{key!r}] must be a LeRobot CameraConfig (e.g. type: opencv), got {cam!r}"
                )
            for attr in ("width", "height", "fps"):  # what LeRobot's RobotConfig demands of a robot's cameras
                if getattr(cam, attr, None) is None:
                    raise ValueError(f"real.cameras[{key!r}].{attr} must be set (the BioTip tracker needs it)")
        for finger in FINGERS:
            pair = [tactile_camera(finger, s) in self.cameras for s in STEREO_SIDES]
            sbs = side_by_side_camera(finger) in self.cameras
            if not ((all(pair) and not sbs) or (sbs and not any(pair))):
                keys = [tactile_camera(finger, s) for s in STEREO_SIDES]
                raise ValueError(
                    f"real.cameras must give the {finger} BioTip either {keys[0]!r} and {keys[1]!r} (a stereo pair) or "
                    f"{side_by_side_camera(finger)!r} (one side-by-side device); got "
                    f"{sorted(k for k in self.cameras if k.startswith(finger))}"
                )
        if set(self.sensor_ids) != set(FINGERS) or not all(self.sensor_ids.values()):
            raise ValueError(f"sensor_ids must name the BioTip of each of {list(FINGERS)}, got {self.sensor_ids}")
        if len(set(self.sensor_ids.values())) != len(FINGERS):
            raise ValueError(f"sensor_ids must differ between fingertips, got {self.sensor_ids}")
        unknown = sorted(set(self.biotip_calibration_files) - set(FINGERS))
        if unknown:
            raise ValueError(f"biotip_calibration_files has unknown fingers {unknown}; allowed: {list(FINGERS)}")
        if not 0.0 < self.min_valid_fraction <= 1.0:
            raise ValueError(f"min_valid_fraction must be in (0, 1], got {self.min_valid_fraction}")
        if self.max_missed_frames < 1:
            raise ValueError(f"max_missed_frames must be >= 1, got {self.max_missed_frames}")
        if not 0 <= self.bus_retries <= 10:
            raise ValueError(f"bus_retries must be in [0, 10], got {self.bus_retries}")
        if not self.camera_timeout_ms > 0:
            raise ValueError(f"camera_timeout_ms must be > 0, got {self.camera_timeout_ms}")
