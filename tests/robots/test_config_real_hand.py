"""The real hand's wiring is a nested draccus config: configs/robot/real.yaml sets all of it and every
field can be overridden from lerobot-record's command line (``--robot.real.*``)."""

from __future__ import annotations

import re
from pathlib import Path

import draccus
import pytest

import lerobot_dextac  # noqa: F401  (registers gex_dextac / gex_kinesthetic)
from lerobot_dextac.features import CAMERAS, FINGERS
from lerobot_dextac.robots.gex_dextac.config_real_hand import RealHandConfig

REAL_YAML = Path(__file__).resolve().parents[2] / "configs" / "robot" / "real.yaml"


def _parse(*args: str):
    from lerobot.scripts.lerobot_record import RecordConfig

    return draccus.parse(RecordConfig, config_path=REAL_YAML, args=list(args))


def test_real_yaml_sets_every_field_of_the_real_hand():
    import yaml

    block = yaml.safe_load(REAL_YAML.read_text())["robot"]["real"]
    fields = {f.name for f in RealHandConfig.__dataclass_fields__.values()}
    assert set(block) == fields, f"real.yaml misses {sorted(fields - set(block))}"
    cfg = _parse().robot
    assert cfg.type == "gex_dextac" and cfg.backend == "real" and cfg.id == "gx11"
    real = cfg.real
    assert real.port == "/dev/ttyUSB0" and real.baudrate == 1_000_000
    assert real.motor_ids == tuple(range(1, 12)) and real.joint_directions == (1.0,) * 11
    assert set(real.cameras) == set(CAMERAS)  # the seven cameras, keyed like the dataset's images
    for key, cam in real.cameras.items():
        assert cam.type == "opencv" and (cam.width, cam.height, cam.fps) == (640, 480, 30), key
    assert str(real.cameras["fixed_rgb"].index_or_path) == "/dev/video0"
    assert real.sensor_ids == {f: f"biotip-{f}" for f in FINGERS}
    real.validate()


def test_every_real_hand_field_is_settable_from_the_command_line():
    # With --config_path, draccus merges a dict given on the command line key by key into the file's.
    cams = ("{fixed_rgb: {type: opencv, index_or_path: /dev/video8, width: 320, height: 240, fps: 15},"
            " index_tactile_right: {type: opencv, index_or_path: 13, width: 640, height: 480, fps: 30}}")
    real = _parse(
        "--robot.real.port=/dev/ttyACM3",
        "--robot.real.baudrate=57600",
        "--robot.real.motor_ids=[11,10,9,8,7,6,5,4,3,2,1]",
        "--robot.real.joint_directions=[-1,1,1,1,1,1,1,1,1,1,-1]",
        f"--robot.real.cameras={cams}",
        "--robot.real.sensor_ids={thumb: s1, index: s2, middle: s3}",
        "--robot.real.biotip_calibration_dir=/tmp/biotips",
        "--robot.real.biotip_calibration_files={middle: /tmp/m.json}",
        "--robot.real.camera_timeout_ms=150",
        "--robot.real.max_missed_frames=4",
        "--robot.real.min_valid_fraction=0.7",
        "--robot.real.bus_retries=3",
        "--robot.real.check_hardware_errors=false",
    ).robot.real
    assert (real.port, real.baudrate) == ("/dev/ttyACM3", 57600)
    assert real.motor_ids == tuple(range(11, 0, -1)) and real.joint_directions[0] == real.joint_directions[-1] == -1.0
    assert (real.cameras["fixed_rgb"].width, real.cameras["fixed_rgb"].fps) == (320, 15)
    assert real.cameras[real.fingertip_cameras("index")["right"]].index_or_path == 13
    assert real.cameras[real.fingertip_cameras("index")["left"]].index_or_path == 3  # from the file
    assert real.sensor_ids["index"] == "s2" and real.biotip_calibration_files == {"middle": "/tmp/m.json"}
    assert (real.camera_timeout_ms, real.max_missed_frames, real.min_valid_fraction, real.bus_retries) == (
        150,
        4,
        0.7,
        3,
    )
    assert real.check_hardware_errors is False
    real.validate()


def test_side_by_side_fingertip_from_the_command_line_alone():
    from lerobot.scripts.lerobot_record import RecordConfig

    cams = ",".join(
        f"{f}_tactile: {{type: opencv, index_or_path: /dev/biotip_{f}, width: 1280, height: 480, fps: 30}}"
        for f in FINGERS
    )
    cfg = draccus.parse(
        RecordConfig,
        args=[
            "--robot.type=gex_dextac",
            "--robot.backend=real",
            f"--robot.real.cameras={{{cams}}}",
            "--teleop.type=gex_kinesthetic",
            "--dataset.repo_id=local/x",
            "--dataset.single_task=t",
        ],
    )
    real = cfg.robot.real
    assert set(real.cameras) == {f"{f}_tactile" for f in FINGERS}  # no fixed camera: none opened
    assert all(set(real.fingertip_cameras(f)) == {"side_by_side"} for f in FINGERS)


@pytest.mark.parametrize(
    ("arg", "message"),
    [
        ("--robot.real.baudrate=115201", r"baudrate 115201 is not a Dynamixel baud rate; allowed"),
        ("--robot.real.motor_ids=[1,2,3]", r"motor_ids must list 11 IDs"),
        ("--robot.real.joint_directions=[2,1,1,1,1,1,1,1,1,1,1]", r"joint_directions must be 11 values of \+1 or -1"),
        ("--robot.real.sensor_ids={thumb: biotip-index}", r"sensor_ids must differ between fingertips"),
        (
            "--robot.real.cameras={pinky_tactile: {type: opencv, index_or_path: 9, width: 640, height: 480, fps: 30}}",
            r"unknown keys \[.pinky_tactile.\]; allowed",
        ),
    ],
)
def test_a_bad_real_hand_value_is_refused_when_the_config_is_parsed(arg, message):
    # draccus wraps the ValueError of __post_init__; the traceback a user sees ends with it.
    with pytest.raises(Exception) as info:
        _parse(arg)
    causes = [info.value]
    while causes[-1].__cause__ is not None:
        causes.append(causes[-1].__cause__)
    assert isinstance(causes[-1], ValueError)
    assert re.search(message, str(causes[-1])), str(causes[-1])
