"""Real GX11 hand with three BioTip fingertips behind the :class:`HandBackend` interface.

Motors: LeRobot's ``DynamixelMotorsBus`` (see :mod:`.motors`). Fingertips: per sensor a stereo
camera pair (two LeRobot cameras, or one side-by-side device split in two) whose images go
through :class:`lerobot_dextac.tactile.stereo.BioTipTracker` (marker detection, matching,
triangulation, eqs. 1-4 against the reference captured at connect). The result is the same
:class:`HandState` the simulator produces: joints in rad (GX11 order), per finger the (415, 3)
marker cloud in mm (sensor frame, NaN where lost), force in N, CoP in mm, the two tactile images
resized to ``tactile_hw`` and a health flag.

Safety: torque is off in teaching mode (the person backdrives the hand), on only in deployment,
and switched off on disconnect and on every error path before the error is raised.

Heavy imports (cv2, dynamixel_sdk, LeRobot cameras) happen at connect, not at import.
"""

from __future__ import annotations

import contextlib
import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_dextac.features import DEFAULT_IMAGE_HW, FINGERS, FIXED_CAMERA, JOINT_NAMES
from lerobot_dextac.hand_state import FingertipFrame, HandState
from lerobot_dextac.lerobot_compat import release_port_lock, set_port_baudrate
from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig
from lerobot_dextac.servo import ServoSettings

logger = logging.getLogger(__name__)

ROBOT_NAME = "gex_dextac"


@dataclass
class RealBackendConfig(RealHandConfig):
    """What :class:`RealHandBackend` runs on: the rig's wiring (:class:`RealHandConfig`, the robot's
    ``--robot.real.*``) plus the settings the robot shares with the simulated hand."""

    # Motor calibration file: the robot's ``Robot.calibration_fpath``. None: LeRobot's default,
    # $HF_LEROBOT_CALIBRATION/robots/gex_dextac/gx11.json.
    calibration_fpath: str | None = None
    motor_settings: ServoSettings = field(default_factory=ServoSettings)
    fixed_camera_hw: tuple[int, int] = DEFAULT_IMAGE_HW  # (H, W) of fixed_rgb in observations (resized)
    tactile_hw: tuple[int, int] = DEFAULT_IMAGE_HW  # (H, W) of the tactile images in observations (resized)
    fps: int = 30
    teaching: bool = True  # True: torque off (kinesthetic teaching); False: deployment, servo on

    def motor_calibration_path(self) -> Path:
        if self.calibration_fpath:
            return Path(self.calibration_fpath).expanduser()
        from lerobot.utils.constants import HF_LEROBOT_CALIBRATION, ROBOTS

        return HF_LEROBOT_CALIBRATION / ROBOTS / ROBOT_NAME / "gx11.json"

    def stereo_calibration_path(self, finger: str) -> Path:
        if finger in self.biotip_calibration_files:
            return Path(self.biotip_calibration_files[finger]).expanduser()
        base = (Path(self.biotip_calibration_dir).expanduser() if self.biotip_calibration_dir
                else self.motor_calibration_path().parent / "biotip")
        return base / f"{self.sensor_ids[finger]}.json"

    def validate(self) -> None:
        super().validate()
        self.motor_settings.validate()


class RealHandError(RuntimeError):
    """Hardware failure of the real hand; the motors were switched to torque off before it was raised."""


class _MissedFrame(Exception):
    pass


# Hardware_Error_Status bits of the X series (ROBOTIS e-Manual, XL330 control table address 70).
HARDWARE_ERROR_BITS = {0x01: "input voltage out of range", 0x04: "overheating", 0x08: "motor encoder fault",
                       0x10: "electrical shock", 0x20: "overload"}


def describe_hardware_error(bits: int) -> str:
    names = [name for bit, name in HARDWARE_ERROR_BITS.items() if bits & bit]
    return ", ".join(names) or f"unknown error bits 0x{bits:02X}"


def _unplugged(err: BaseException) -> bool:
    """The serial adapter itself is gone (pyserial raises OSError / SerialException on a vanished tty)."""
    while err is not None:
        if (isinstance(err, OSError) and not isinstance(err, ConnectionError)) or type(
            err
        ).__name__ == "SerialException":
            return True
        err = err.__cause__ or err.__context__
    return False


def _describe(cam) -> str:
    cfg = getattr(cam, "config", None)
    where = getattr(cfg, "index_or_path", None) or getattr(cfg, "serial_number_or_name", None)
    return f"{type(cam).__name__} {where}" if where is not None else type(cam).__name__


def _read_frame(cam, what: str, timeout_ms: float) -> np.ndarray:
    try:
        frame = cam.async_read(timeout_ms=timeout_ms)
    except TimeoutError as err:
        raise _MissedFrame(f"{what} ({_describe(cam)}) delivered no frame within {timeout_ms:.0f} ms: {err}") from err
    if frame is None or not isinstance(frame, np.ndarray) or frame.ndim != 3:
        raise _MissedFrame(f"{what} ({_describe(cam)}) delivered {type(frame).__name__}, not an HxWx3 image")
    return frame


def _resize(img: np.ndarray, hw: tuple[int, int]) -> np.ndarray:
    import cv2

    h, w = hw
    return img if img.shape[:2] == (h, w) else cv2.resize(img, (w, h), interpolation=cv2.INTER_AREA)


class _Fingertip:
    """One BioTip: its camera(s), tracker, and missed-frame count."""

    def __init__(self, finger: str, sensor_id: str, cameras: dict, tracker):
        self.finger, self.sensor_id, self.cameras, self.tracker = finger, sensor_id, cameras, tracker
        self.missed = 0

    def grab(self, timeout_ms: float) -> tuple[np.ndarray, np.ndarray]:
        from lerobot_dextac.tactile.stereo import split_side_by_side

        name = f"{self.finger} BioTip {self.sensor_id!r}"
        if "side_by_side" in self.cameras:
            return split_side_by_side(
                _read_frame(self.cameras["side_by_side"], f"{name} side-by-side camera", timeout_ms)
            )
        return (
            _read_frame(self.cameras["left"], f"{name} left camera", timeout_ms),
            _read_frame(self.cameras["right"], f"{name} right camera", timeout_ms),
        )


class RealHandBackend:
    """:class:`~lerobot_dextac.robots.gex_dextac.backend.HandBackend` over the real hardware.

    ``bus_factory(config) -> DynamixelMotorsBus`` defaults to LeRobot's; ``cameras`` are LeRobot
    ``Camera`` objects keyed like ``config.cameras`` (the robot's ``cameras``, built unconnected as every
    LeRobot robot builds them), else made here with LeRobot's ``make_cameras_from_configs``; tests inject a
    fake serial port and rendered cameras.

    Without a motor calibration file, :meth:`connect` opens the motors only (torque off) so that
    :meth:`calibrate` can run (the ``lerobot-calibrate`` flow); reading state and deployment refuse
    until the hand is calibrated.
    """

    def __init__(self, config: RealBackendConfig, *, bus_factory=None, cameras: dict | None = None):
        config.validate()
        self.config = config
        self._bus_factory = bus_factory or _default_bus_factory
        self._cameras = cameras
        self.bus = None
        self.fingertips: dict[str, _Fingertip] = {}
        self.fixed_camera = None
        self.calibration: dict = {}
        self._teaching = config.teaching
        self._directions = np.asarray(config.joint_directions, dtype=np.float64)
        self._limits = None
        self._fixed_missed = 0

    # ---- connection ----------------------------------------------------------------------------

    @property
    def is_connected(self) -> bool:
        return self.bus is not None and self.bus.is_connected

    @property
    def teaching(self) -> bool:
        return self._teaching

    @property
    def is_calibrated(self) -> bool:
        return bool(self.calibration) and self._limits is not None

    def connect(self, calibrate: bool = False) -> None:
        """Open the bus (pinging all 11 IDs), switch torque off, load the motor calibration and
        write it to the motors (or run it when ``calibrate`` and there is none), configure
        current-based position mode, open the fixed and tactile cameras, load each stereo calibration
        and tare each sensor (gel untouched!), then apply the teaching flag. Any failure leaves the
        motors with torque off and everything closed."""
        from lerobot_dextac.robots.gex_dextac import motors

        if self.is_connected:
            raise RealHandError("GX11 real backend is already connected")
        try:
            self.bus = self._bus_factory(self.config)
            # The SDK opens the port at the handler's stored baud rate, and the handshake pings at it.
            set_port_baudrate(self.bus, self.config.baudrate)
            try:
                self.bus.connect(handshake=True)
            except RuntimeError as err:  # LeRobot's handshake: missing IDs / wrong models
                missing = self._silent_motors()
                raise RealHandError(
                    f"GX11 on {self.config.port!r}: motor check failed; not answering: {missing or 'see below'} "
                    f"(configured joint: ID {dict(zip(JOINT_NAMES, self.config.motor_ids, strict=False))}):\n{err}"
                ) from err
            except ConnectionError as err:
                cause = err.__cause__ if err.__cause__ is not None else err
                raise RealHandError(
                    f"GX11: cannot open the Dynamixel port {self.config.port!r} ({' '.join(str(cause).split())}); "
                    "check the U2D2 cable and the port name (`lerobot-find-port`)"
                ) from err
            self.bus.set_baudrate(self.config.baudrate)
            self.bus.disable_torque()  # before any EEPROM write, and safe whatever the hand's state
            path = self.config.motor_calibration_path()
            if path.is_file():
                self.calibration = motors.load_motor_calibration(path, self.config.motor_ids)
                self.bus.write_calibration(self.calibration)
                self._limits = motors.calibrated_limits_rad(self.calibration, self._directions)
            elif calibrate:
                self.calibrate()
            motors.configure_bus(self.bus, self.config.motor_settings)
            if not self.is_calibrated:
                logger.warning(
                    "GX11: no motor calibration at %s: motors connected with torque off, cameras not opened; run "
                    "`lerobot-calibrate --robot.type=gex_dextac --robot.backend=real`",
                    path,
                )
                self._teaching = True
                return
            if not self.fingertips:  # calibrate() above opens them
                self._open_cameras()
            self.set_teaching(self.config.teaching)
        except BaseException:
            self._shutdown()
            raise
        logger.info("GX11 real backend connected on %s", self.config.port)

    def calibrate(self, input_fn=input) -> None:
        """LeRobot-style motor calibration (torque off), saved to ``<calibration_dir>/<robot_id>.json``."""
        from lerobot_dextac.robots.gex_dextac import motors

        if self.bus is None or not self.bus.is_connected:
            raise RealHandError("connect the GX11 bus before calibrating")
        try:
            calib = motors.run_calibration(self.bus, input_fn=input_fn)
            path = motors.save_motor_calibration(calib, self.config.motor_calibration_path())
            self.calibration = calib
            self._limits = motors.calibrated_limits_rad(calib, self._directions)
            self._teaching = True
            logger.info("GX11 motor calibration saved to %s", path)
            if not self.fingertips:  # connected motors-only for want of a calibration: finish connecting
                self._open_cameras()
        except BaseException:
            self._torque_off_quietly()
            raise

    def _open_cameras(self) -> None:
        from lerobot_dextac.tactile.stereo import BioTipTracker, StereoCalibration, TrackerConfig

        if self._cameras is None:
            self._cameras = make_hand_cameras(self.config)
        if FIXED_CAMERA in self.config.cameras:
            cam = self._cameras[FIXED_CAMERA]
            self.fixed_camera = cam
            try:
                cam.connect()
            except Exception as err:
                raise RealHandError(f"fixed camera ({_describe(cam)}) failed to open: {err}") from err
        tracker_cfg = TrackerConfig(min_valid_fraction=self.config.min_valid_fraction)
        for finger in FINGERS:
            sensor_id = self.config.sensor_ids[finger]
            calib = StereoCalibration.load(self.config.stereo_calibration_path(finger), expected_sensor_id=sensor_id)
            cams = {side: self._cameras[name] for side, name in self.config.fingertip_cameras(finger).items()}
            tip = _Fingertip(finger, sensor_id, cams, BioTipTracker(calib, tracker_cfg))
            self.fingertips[finger] = tip  # registered before connecting, so a failure closes it too
            for side, cam in cams.items():
                try:
                    cam.connect()
                except Exception as err:
                    raise RealHandError(
                        f"{finger} BioTip {sensor_id!r}: {side} camera ({_describe(cam)}) failed to open: {err}"
                    ) from err
            try:
                left, right = tip.grab(self.config.camera_timeout_ms * 5)
                tip.tracker.tare(left, right)  # P_i(0): the gel must be untouched now
            except (_MissedFrame, RuntimeError, ValueError) as err:
                raise RealHandError(f"{finger} BioTip {sensor_id!r}: cannot tare: {err}") from None

    def disconnect(self) -> None:
        """Torque off, close the bus and the cameras. Safe to call twice."""
        self._shutdown()

    def _shutdown(self) -> None:
        self._torque_off_quietly()
        if self.bus is not None:
            with contextlib.suppress(Exception):
                if self.bus.is_connected:
                    self.bus.disconnect(disable_torque=False)  # torque already off (with retries)
        cams = [c for tip in self.fingertips.values() for c in tip.cameras.values()]
        for cam in cams + ([self.fixed_camera] if self.fixed_camera is not None else []):
            with contextlib.suppress(Exception):
                if cam.is_connected:
                    cam.disconnect()
        self.fingertips = {}
        self.fixed_camera = None
        self.bus = None

    def _torque_off_quietly(self) -> list[str]:
        """Best effort, motor by motor: on an error path the bus may be the thing that failed, and
        LeRobot's ``disable_torque`` stops at the first motor that does not answer, leaving the rest on.
        Returns the joints that could not be reached (their torque may still be on)."""
        if self.bus is None or not self.bus.is_connected:
            return []
        release_port_lock(self.bus)  # a failed transfer can leave the SDK's lock set
        unreached = []
        for name in JOINT_NAMES:
            try:
                self.bus.write("Torque_Enable", name, 0, num_retry=3)
            except (ConnectionError, OSError) as err:
                unreached.append(name)
                logger.debug("GX11: torque off of %s failed: %s", name, err)
            except Exception as err:  # noqa: BLE001 - the reply arrived, with an error status: written
                logger.debug("GX11: torque off of %s answered with an error: %s", name, err)
        if unreached:
            logger.error("GX11: could not switch torque off on %s: cut the hand's power", unreached)
        else:
            self._teaching = True
        return unreached

    def _silent_motors(self) -> list[str]:
        """The joints that do not answer a ping now (after a failed transfer)."""
        silent = []
        for name, i in zip(JOINT_NAMES, self.config.motor_ids, strict=False):
            try:
                if self.bus.ping(i, num_retry=1) is None:
                    silent.append(f"{name} (ID {i})")
            except Exception:  # noqa: BLE001
                silent.append(f"{name} (ID {i})")
        return silent

    @contextlib.contextmanager
    def _hardware(self, what: str, need_calibration: bool = True):
        """Run a hardware step; on any failure switch torque off, then raise naming the step."""
        if not self.is_connected:
            raise RealHandError(f"GX11 real backend is not connected ({what})")
        if need_calibration and not self.is_calibrated:
            raise RealHandError(
                f"GX11 is not calibrated ({what}): run `lerobot-calibrate --robot.type=gex_dextac --robot.backend=real`"
            )
        try:
            yield
        except RealHandError:
            self._torque_off_quietly()
            raise
        except Exception as err:
            if _unplugged(err):
                cause = (
                    f"the serial adapter stopped responding ({err}): the USB cable or U2D2 was unplugged "
                    f"or lost power; reconnect it and check `lerobot-find-port`"
                )
            elif isinstance(err, ConnectionError):
                silent = self._silent_motors()
                cause = (
                    f"{' '.join(str(err).split())}; not answering: {silent}: check their cables and the daisy "
                    f"chain behind them"
                    if silent
                    else f"{' '.join(str(err).split())} ({self.config.bus_retries + 1} tries; every motor answers a "
                    f"ping now: noise on the line? check the cable and its shielding)"
                )
            else:
                cause = str(err)
            unreached = self._torque_off_quietly()
            safety = (
                "torque switched off"
                if not unreached
                else f"torque could NOT be switched off on {unreached}: they hold their last goal; cut the hand's power"
            )
            raise RealHandError(f"GX11 {what} failed on {self.config.port!r}: {cause} ({safety})") from err

    # ---- modes -------------------------------------------------------------------------------

    def set_teaching(self, teaching: bool) -> None:
        """True: torque off, the hand is backdriven by the person. False: hold the present pose
        (goal := present position, so nothing jumps), then torque on in current-based position mode."""
        what = "switching to " + ("teaching (torque off)" if teaching else "deployment (torque on)")
        with self._hardware(what, need_calibration=not teaching):
            if teaching:
                self.bus.disable_torque()
            else:
                present = self.bus.sync_read("Present_Position", normalize=False)
                self.bus.sync_write("Goal_Position", present, normalize=False)
                self.bus.enable_torque()
        self._teaching = bool(teaching)

    # ---- I/O ---------------------------------------------------------------------------------

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) rad: calibrated range of motion within the URDF limits."""
        from lerobot_dextac.robots.gex_dextac import motors

        if self._limits is None:
            return motors.URDF_LOWER_RAD.copy(), motors.URDF_UPPER_RAD.copy()
        return self._limits[0].copy(), self._limits[1].copy()

    def read_joints(self) -> np.ndarray:
        """(11,) rad, GX11 joint order."""
        from lerobot_dextac.robots.gex_dextac import motors

        with self._hardware("reading joint positions"):
            ticks = self.bus.sync_read("Present_Position", normalize=False, num_retry=self.config.bus_retries)
        return motors.ticks_to_rad([ticks[n] for n in JOINT_NAMES], self._directions)

    def check_hardware_errors(self) -> None:
        """Raise (torque off) naming each motor whose Hardware_Error_Status is set."""
        with self._hardware("reading hardware error status"):
            status = self.bus.sync_read("Hardware_Error_Status", normalize=False, num_retry=self.config.bus_retries)
            bad = {n: v for n, v in status.items() if v}
            if bad:
                what = "; ".join(
                    f"{n} (ID {self.bus.motors[n].id}): {describe_hardware_error(v)}" for n, v in bad.items()
                )
                raise RealHandError(
                    f"GX11 motor hardware error: {what}. The motor switched its torque off; remove the load (or let it "
                    f"cool), then power-cycle the hand (or reboot the motor) before reconnecting. Torque switched off."
                )

    def read_state(self) -> HandState:
        q = self.read_joints()
        if self.config.check_hardware_errors:
            self.check_hardware_errors()
        with self._hardware("reading the cameras"):
            tips = {finger: self._read_fingertip(tip) for finger, tip in self.fingertips.items()}
            fixed = self._read_fixed()
        return HandState(joints_rad=q, fingertips=tips, fixed_rgb=fixed)

    def _missed(self, count: int, err: Exception) -> None:
        if count >= self.config.max_missed_frames:
            raise RealHandError(
                f"{err}; {count} frames in a row missed (camera unplugged or stalled). Torque switched off."
            ) from None

    def _read_fixed(self) -> np.ndarray | None:
        if self.fixed_camera is None:
            return None
        try:
            img = _read_frame(self.fixed_camera, "fixed camera", self.config.camera_timeout_ms)
        except _MissedFrame as err:
            self._fixed_missed += 1
            self._missed(self._fixed_missed, err)
            return None
        self._fixed_missed = 0
        return _resize(img, self.config.fixed_camera_hw)

    def _read_fingertip(self, tip: _Fingertip) -> FingertipFrame:
        try:
            left, right = tip.grab(self.config.camera_timeout_ms)
        except _MissedFrame as err:
            tip.missed += 1
            self._missed(tip.missed, err)
            # A short dropout: report the sensor unhealthy for this step (markers masked, no force).
            lost = tip.tracker.lost_frame()
            return FingertipFrame(markers_mm=lost.markers_mm, force_n=0.0, cop_mm=np.zeros(2), images={}, healthy=False)
        tip.missed = 0
        frame = tip.tracker.process(left, right)
        return FingertipFrame(
            markers_mm=frame.markers_mm,
            force_n=float(frame.force_n),
            cop_mm=np.asarray(frame.cop_mm, dtype=np.float64),
            images={"left": _resize(left, self.config.tactile_hw), "right": _resize(right, self.config.tactile_hw)},
            healthy=bool(frame.healthy),
        )

    def command_joints(self, q_target_rad: np.ndarray) -> None:
        """Send 11 joint targets (rad). Ignored in teaching mode (torque is off, the person moves
        the hand); otherwise clipped to :meth:`joint_limits` as a last guard and written as one
        sync write of Goal_Position ticks."""
        from lerobot_dextac.robots.gex_dextac import motors

        q = np.asarray(q_target_rad, dtype=np.float64).reshape(-1)
        if q.shape != (len(JOINT_NAMES),):
            raise ValueError(f"q_target_rad must have {len(JOINT_NAMES)} values (GX11 joint order), got {q.shape}")
        if self._teaching:
            return
        lo, hi = self.joint_limits()
        ticks = motors.rad_to_ticks(np.clip(q, lo, hi), self._directions)
        with self._hardware("commanding joints"):
            self.bus.sync_write(
                "Goal_Position", {n: int(t) for n, t in zip(JOINT_NAMES, ticks, strict=False)}, normalize=False
            )

    def tactile_parameters(self) -> dict:
        """What the force/CoP readout uses now (as the simulated hand's): reference clouds P_i(0) captured at
        the last tare (mm), the force gain (N/mm; per finger when the sensors' calibrations differ) and the
        press threshold (mm) of eqs. (1)-(4)."""
        from lerobot_dextac.tactile import biotip

        gains = {f: float(tip.tracker.calib.force_gain_n_per_mm) for f, tip in self.fingertips.items()}
        thr = {tip.tracker.cfg.press_threshold_mm for tip in self.fingertips.values()} - {None}
        return {
            "reference_mm": {
                f: np.asarray(tip.tracker.reference_mm, dtype=np.float64).copy()
                for f, tip in self.fingertips.items()
                if tip.tracker.reference_mm is not None
            },
            "force_gain_n_per_mm": (
                gains if len(set(gains.values())) > 1 else next(iter(gains.values()), biotip.FORCE_GAIN_N_PER_MM)
            ),
            "press_threshold_mm": float(thr.pop()) if thr else biotip.PRESS_THRESHOLD_MM,
            "min_contact_markers": biotip.MIN_CONTACT_MARKERS,
            "cop_min_force_n": biotip.COP_MIN_FORCE_N,
        }

    def retare(self) -> None:
        """Capture new reference clouds P_i(0) (gel untouched)."""
        with self._hardware("re-taring the BioTips"):
            for tip in self.fingertips.values():
                try:
                    tip.tracker.tare(*tip.grab(self.config.camera_timeout_ms * 5))
                except _MissedFrame as err:
                    raise RealHandError(str(err)) from None


def _default_bus_factory(config: RealBackendConfig):
    from lerobot_dextac.robots.gex_dextac.motors import make_bus

    return make_bus(config.port, config.motor_ids)


def make_hand_cameras(config: RealHandConfig) -> dict:
    """LeRobot ``Camera`` objects of the fixed and tactile cameras, keyed like ``config.cameras`` (the
    dataset's image names), not connected: what a LeRobot robot keeps in ``robot.cameras``."""
    from lerobot.cameras.utils import make_cameras_from_configs

    return make_cameras_from_configs(config.cameras)
