"""GX11 motors through LeRobot's ``DynamixelMotorsBus``: bus setup, LeRobot-style calibration,
radians <-> ticks.

Hardware facts (``shared/reference/gx11-kinematics.md``): 11 x Dynamixel XL330-M288-T, protocol 2.0,
1 Mbps, IDs 1-11 in GX11 joint order (thumb joint1-3, index joint4-7, middle joint8-11), operating
mode 5 (current-based position: position control with a current ceiling, the "force-limited"
mode of the GX11 driver), current limit 800 mA, goal current 300 mA, goal PWM 800 (max 885):
:class:`lerobot_dextac.servo.ServoSettings`, the object the simulation reads too.

Calibration follows LeRobot's Dynamixel robots (koch_follower): with torque off the person holds
the hand in the **zero pose** (every joint at its URDF zero: fingers straight) and
``set_half_turn_homings`` writes homing offsets so each motor reads :data:`ZERO_TICK` there; then
every joint is moved through its range and ``record_ranges_of_motion`` stores min/max ticks. The
result is a ``dict[str, MotorCalibration]`` saved as JSON in the robot's calibration directory
(``<calibration_dir>/<robot id>.json``, the file ``lerobot-calibrate`` writes for every robot).

Angles: q [rad] = direction * (present_ticks - ZERO_TICK) * 2 pi / 4096, with ``direction`` = +1
or -1 per joint (motor horn orientation against the URDF joint axis).
"""

from __future__ import annotations

import json
import logging
import math
from pathlib import Path

import numpy as np

from lerobot_dextac.features import JOINT_NAMES
from lerobot_dextac.servo import CURRENT_BASED_POSITION, ServoSettings  # registers shared with the simulation

logger = logging.getLogger(__name__)

MOTOR_MODEL = "xl330-m288"
MODEL_NUMBER = 1200  # XL330-M288 model number (Model_Number register)
TICKS_PER_REV = 4096
RAD_PER_TICK = 2.0 * math.pi / TICKS_PER_REV  # 0.087891 deg
# Present position at the zero pose after half-turn homing: int((4096 - 1) / 2), as LeRobot writes it.
ZERO_TICK = (TICKS_PER_REV - 1) // 2
# URDF joint limits (rad), GX11 joint order, from the kinematics table.
URDF_LOWER_RAD = np.array([0.0, -0.25, -0.25, -0.3, -0.6, -0.506, -0.366, -0.314, -0.6, -0.506, -0.366])
URDF_UPPER_RAD = np.array([2.1, 1.7, 1.7, 1.6, 0.6, 1.885, 2.042, 2.23, 0.6, 1.885, 2.042])


def check_motor_ids(motor_ids) -> tuple[int, ...]:
    ids = tuple(int(i) for i in motor_ids)
    if len(ids) != len(JOINT_NAMES):
        raise ValueError(f"motor_ids must list {len(JOINT_NAMES)} IDs (one per GX11 joint), got {len(ids)}: {ids}")
    if len(set(ids)) != len(ids) or not all(0 <= i <= 252 for i in ids):
        raise ValueError(f"motor_ids must be distinct Dynamixel IDs in 0..252, got {ids}")
    return ids


def check_directions(directions) -> np.ndarray:
    d = np.asarray(directions, dtype=np.float64)
    if d.shape != (len(JOINT_NAMES),) or not np.all(np.isin(d, (-1.0, 1.0))):
        raise ValueError(f"joint_directions must be {len(JOINT_NAMES)} values of +1 or -1, got {tuple(directions)}")
    return d


def make_bus(port: str, motor_ids=tuple(range(1, 12)), calibration: dict | None = None):
    """A ``DynamixelMotorsBus`` for the 11 GX11 joints (not connected). Motor names are the GX11
    joint names (``joint1``..``joint11``)."""
    from lerobot.motors import Motor, MotorNormMode

    from lerobot_dextac.extras import require

    require("dynamixel_sdk", "real", "the real GX11's Dynamixel bus")
    from lerobot.motors.dynamixel import DynamixelMotorsBus

    ids = check_motor_ids(motor_ids)
    # norm_mode is required by LeRobot but unused: positions are read raw and converted here.
    motors = {name: Motor(i, MOTOR_MODEL, MotorNormMode.DEGREES) for name, i in zip(JOINT_NAMES, ids, strict=False)}
    return DynamixelMotorsBus(port=port, motors=motors, calibration=calibration or {})


# ---- conversions ----------------------------------------------------------------------------


def ticks_to_rad(ticks, directions=None) -> np.ndarray:
    """Present_Position ticks (11,) after homing -> joint angles (11,) rad."""
    d = np.ones(len(JOINT_NAMES)) if directions is None else check_directions(directions)
    return d * (np.asarray(ticks, dtype=np.float64) - ZERO_TICK) * RAD_PER_TICK


def rad_to_ticks(q_rad, directions=None) -> np.ndarray:
    """Joint angles (11,) rad -> Goal_Position ticks (11,), int64, rounded to the nearest tick."""
    q = np.asarray(q_rad, dtype=np.float64)
    if not np.isfinite(q).all():
        bad = [JOINT_NAMES[i] for i in np.nonzero(~np.isfinite(q))[0]]
        raise ValueError(f"joint targets must be finite, got NaN/inf for {bad}")
    d = np.ones(len(JOINT_NAMES)) if directions is None else check_directions(directions)
    return np.rint(ZERO_TICK + d * q / RAD_PER_TICK).astype(np.int64)


def calibrated_limits_rad(calibration: dict, directions=None) -> tuple[np.ndarray, np.ndarray]:
    """(lower, upper) rad: the recorded range of motion intersected with the URDF limits (mode 5
    ignores the motors' position-limit registers, so the limits are enforced in software)."""
    mins = np.array([calibration[n].range_min for n in JOINT_NAMES], dtype=np.float64)
    maxs = np.array([calibration[n].range_max for n in JOINT_NAMES], dtype=np.float64)
    a, b = ticks_to_rad(mins, directions), ticks_to_rad(maxs, directions)
    lo, hi = np.minimum(a, b), np.maximum(a, b)
    return np.maximum(lo, URDF_LOWER_RAD), np.minimum(hi, URDF_UPPER_RAD)


# ---- calibration files ----------------------------------------------------------------------


class MotorCalibrationError(ValueError):
    """A motor calibration file is missing, corrupted, or does not match the configured motors."""


def load_motor_calibration(path: str | Path, motor_ids=tuple(range(1, 12))) -> dict:
    """Read a LeRobot motor calibration JSON (``dict[str, MotorCalibration]``) and check it names
    the 11 GX11 joints with the configured IDs and sane ranges."""
    import draccus
    from lerobot.motors import MotorCalibration

    path = Path(path)
    ids = check_motor_ids(motor_ids)
    if not path.is_file():
        raise MotorCalibrationError(
            f"motor calibration file {str(path)!r} not found; run "
            "`lerobot-calibrate --robot.type=gex_dextac --robot.backend=real ...`"
        )
    try:
        json.loads(path.read_text())
        with open(path) as f, draccus.config_type("json"):
            calib = draccus.load(dict[str, MotorCalibration], f)
    except Exception as err:  # draccus raises several types for malformed content
        raise MotorCalibrationError(f"motor calibration file {str(path)!r} is corrupted: {err}") from None
    missing = [n for n in JOINT_NAMES if n not in calib]
    extra = [n for n in calib if n not in JOINT_NAMES]
    if missing or extra:
        raise MotorCalibrationError(
            f"motor calibration file {str(path)!r} does not describe a GX11: missing {missing}, unexpected {extra} "
            f"(expected {list(JOINT_NAMES)})"
        )
    for name, mid in zip(JOINT_NAMES, ids, strict=False):
        c = calib[name]
        if c.id != mid:
            raise MotorCalibrationError(
                f"motor calibration file {str(path)!r}: {name} has ID {c.id}, the config says {mid} "
                "(a file from another hand?)"
            )
        if not c.range_min < c.range_max:
            raise MotorCalibrationError(
                f"motor calibration file {str(path)!r}: {name} range_min {c.range_min} >= range_max {c.range_max}"
            )
        if not c.range_min <= ZERO_TICK <= c.range_max:
            raise MotorCalibrationError(
                f"motor calibration file {str(path)!r}: {name} zero pose tick {ZERO_TICK} lies outside its recorded "
                f"range {c.range_min}..{c.range_max}"
            )
    return calib


def save_motor_calibration(calibration: dict, path: str | Path) -> Path:
    """Write ``dict[str, MotorCalibration]`` as LeRobot does (draccus JSON, indent 4)."""
    import draccus

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    with open(tmp, "w") as f, draccus.config_type("json"):
        draccus.dump(calibration, f, indent=4)
    tmp.replace(path)
    return path


def configure_bus(bus, settings: ServoSettings) -> None:
    """Write the deployment registers with torque off (EEPROM registers refuse writes otherwise)."""
    settings.validate()
    bus.disable_torque()
    bus.configure_motors(return_delay_time=settings.return_delay_time)
    for motor in bus.motors:
        bus.write("Operating_Mode", motor, settings.operating_mode)
        bus.write("Current_Limit", motor, settings.current_limit_ma)
        bus.write("Goal_Current", motor, settings.goal_current_ma)
        bus.write("Goal_PWM", motor, settings.goal_pwm)


def run_calibration(bus, input_fn=input) -> dict:
    """Interactive LeRobot-style calibration (torque off throughout); returns the new calibration
    (also written to the motors). ``input_fn`` is the prompt (tests pass a stub)."""
    from lerobot.motors import MotorCalibration

    bus.disable_torque()
    for motor in bus.motors:
        bus.write("Operating_Mode", motor, CURRENT_BASED_POSITION)
    input_fn("Hold the GX11 in its zero pose (all fingers straight, URDF q = 0) and press ENTER...")
    homings = bus.set_half_turn_homings()
    print("Move every joint through its whole range of motion. Recording; press ENTER to stop...")
    mins, maxs = bus.record_ranges_of_motion()
    calib = {
        motor: MotorCalibration(
            id=m.id,
            drive_mode=0,
            homing_offset=int(homings[motor]),
            range_min=int(mins[motor]),
            range_max=int(maxs[motor]),
        )
        for motor, m in bus.motors.items()
    }
    bus.write_calibration(calib)
    return calib
