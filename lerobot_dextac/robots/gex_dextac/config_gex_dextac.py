"""Config of the ``gex_dextac`` robot: the GX11 hand with three BioTip fingertips.

Kept cheap to import (no MuJoCo, no hardware SDK): LeRobot's plugin discovery imports it on every CLI
call. Units are in the field names: ``_rad`` radians, ``_n`` newtons, ``_mm`` millimetres, ``_hw``
(height, width) pixels.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from lerobot.cameras.configs import CameraConfig
from lerobot.robots.config import RobotConfig

from lerobot_dextac.controller.config_tactile_controller import TactileControllerConfig
from lerobot_dextac.features import CAMERAS, DEFAULT_IMAGE_HW, FPS
from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig, allowed_camera_keys
from lerobot_dextac.servo import ServoSettings
from lerobot_dextac.sim.syringe import syringe_spec  # numpy only, no MuJoCo
from lerobot_dextac.task_settings import START_MODES, check_choice, check_image_hw

BACKENDS: tuple[str, ...] = ("sim", "real")
MODES: tuple[str, ...] = ("teaching", "deployment")
DEFAULT_WORLD_ID = "gx11"


@RobotConfig.register_subclass("gex_dextac")
@dataclass
class GexDextacConfig(RobotConfig):
    # "sim" (MuJoCo, default) or "real" (Dynamixel XL330 + BioTip cameras, see real_backend.py).
    backend: str = "sim"
    # "teaching": motors backdrivable (torque off), the hand is moved by a person (the gex_kinesthetic
    # teleoperator) and send_action commands nothing. "deployment": position servos on, send_action
    # drives the hand.
    mode: str = "teaching"
    # Robot and gex_kinesthetic teleoperator with the same world_id share one simulated world / one
    # hardware handle (LeRobot builds them separately).
    world_id: str = DEFAULT_WORLD_ID
    fps: int = FPS  # frames per second of recording and control; fixed at 30 Hz (the sim's control step)

    # ---- simulated hand (backend == "sim")
    syringe_ml: int = 30  # 20, 30, 50 or 60
    # Seed of the first episode; the k-th taught demonstration on this world uses seed + k.
    seed: int = 0
    start: str = "open"  # "open" (Experiment A) or "grasped" (Experiment B)
    fixed_camera_hw: tuple[int, int] = DEFAULT_IMAGE_HW  # (height, width) of the fixed RGB camera; paper: 480x640
    tactile_hw: tuple[int, int] = DEFAULT_IMAGE_HW  # each of the six tactile images

    # ---- safety limits, applied by send_action in both modes (and to the recorded action)
    max_joint_step_rad: float = 0.10  # largest joint target change per frame from the measured joints
    max_force_n: float = 6.0  # commanded fingertip normal force F_d is clipped to [0, max_force_n]
    max_cop_mm: float = 9.0  # commanded CoP C_d is clipped to this radius from the dome axis
    # Consecutive bad frames of one BioTip or the fixed camera (dropped, occluded, NaN, wrong shape) ridden
    # out by repeating its last good frame (0.5 s at 30 Hz) before a SensorFault stops the hand.
    max_held_sensor_frames: int = 15

    # ---- marker clouds: declare the three (415, 3) clouds, their masks and the CoP flags as observation
    # features (the demos' layout), so lerobot-record writes them itself (through the reach
    # lerobot_compat.install_record_array_features). False: the features of a dataset recorded before, or
    # without them (resume one with false; `lerobot-dextac-add-markers --root=ROOT` adds them from the log).
    dataset_markers: bool = True
    # Also log every observation's clouds beside the recording (see marker_log.py), for add-markers; about
    # 15 kB per frame. None: only when dataset_markers is false (the dataset then lacks the clouds).
    log_markers: bool | None = None
    # Folder of the marker logs; None: $HF_LEROBOT_HOME/marker_logs/gex_dextac/<id>.
    marker_log_dir: str | None = None
    # With lerobot-record --display_data=true (rerun): also show each fingertip's 3-D marker cloud, coloured
    # by displacement, and its CoP, beside LeRobot's live images and scalars.
    display_markers: bool = True

    # ---- the XL330 servos, both backends: registers written on the real hand, torque ceiling of the
    # simulated one (--robot.servo.goal_current_ma=...; see lerobot_dextac.servo)
    servo: ServoSettings = field(default_factory=ServoSettings)

    # ---- deployment: the tactile controller between the action and the joint targets
    # (--robot.controller.mode=position|force|force_cop, or from_policy: the default, the --policy.path
    # checkpoint's mode, else force_cop; gains and clamps, see TactileControllerConfig)
    controller: TactileControllerConfig = field(default_factory=TactileControllerConfig)

    # ---- extra views, both backends: any registered LeRobot CameraConfig (opencv, intelrealsense, a camera
    # plugin's type), e.g. --robot.cameras='{wrist: {type: opencv, index_or_path: /dev/video8, width: 640,
    # height: 480, fps: 30}}'; recorded as observation.images.<name>, not read by the policy or the controller.
    cameras: dict[str, CameraConfig] = field(default_factory=dict)

    # ---- real hand (backend == "real"): port, motor IDs and directions, the seven cameras (LeRobot
    # CameraConfigs), BioTip ids and calibrations (--robot.real.port=..., see config_real_hand.py)
    real: RealHandConfig = field(default_factory=RealHandConfig)

    def __post_init__(self) -> None:
        super().__post_init__()
        from lerobot_dextac.lerobot_compat.rollout import install_rollout_support

        install_rollout_support()  # stock lerobot-rollout, if loaded after the plugin (idempotent, 10 ms)
        from lerobot_dextac.lerobot_compat.recording import install_record_array_features

        install_record_array_features()  # stock lerobot-record, if loaded (idempotent)
        if self.log_markers is None:
            self.log_markers = not self.dataset_markers
        from lerobot_dextac.policies.dextac_act.configuration_dextac_act import controller_for_deployment

        self.controller = controller_for_deployment(self.controller, "--robot.controller.mode")
        if self.backend not in BACKENDS:
            raise ValueError(f"unknown gex_dextac backend {self.backend!r}; allowed: {list(BACKENDS)}")
        if self.mode not in MODES:
            raise ValueError(f"unknown gex_dextac mode {self.mode!r}; allowed: {list(MODES)}")
        check_choice("start", self.start, START_MODES)
        syringe_spec(self.syringe_ml)  # ValueError naming the size and the allowed ones
        if self.fps != FPS:
            raise ValueError(f"gex_dextac runs at {FPS} Hz (one simulated control step per frame), got fps={self.fps}")
        if not self.world_id:
            raise ValueError("world_id must be a non-empty string")
        if self.id is None:  # names the calibration file (Robot.calibration_fpath): <calibration_dir>/<id>.json
            self.id = self.world_id
        if self.backend == "real":
            self.real.validate()
        self._check_extra_cameras()
        self.fixed_camera_hw = check_image_hw("fixed_camera_hw", self.fixed_camera_hw)
        self.tactile_hw = check_image_hw("tactile_hw", self.tactile_hw)
        self.servo.validate()  # a clear error naming the register value and its range
        if not 0 <= int(self.max_held_sensor_frames) <= 300:
            raise ValueError(f"max_held_sensor_frames must be in [0, 300] frames, got {self.max_held_sensor_frames!r}")
        for name in ("max_joint_step_rad", "max_force_n", "max_cop_mm"):
            if not float(getattr(self, name)) > 0:
                raise ValueError(f"{name} must be > 0, got {getattr(self, name)!r}")

    def _check_extra_cameras(self) -> None:
        hand = set(CAMERAS) | set(allowed_camera_keys())
        for name, cam in self.cameras.items():
            if name in hand:
                raise ValueError(
                    f"cameras[{name!r}]: {name!r} is one of the hand's own cameras "
                    f"({sorted(hand)}); set those under --robot.real.cameras, and name extra views otherwise"
                )
            if not isinstance(cam, CameraConfig):  # width, height and fps: LeRobot's RobotConfig checks them
                raise ValueError(f"cameras[{name!r}] must be a LeRobot CameraConfig (e.g. type: opencv), got {cam!r}")
