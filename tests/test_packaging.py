"""A built wheel installs and works in a clean venv: LeRobot's own lerobot-record finds the robot, discovery
registers every type, and the simulated hand records with none of the optional extras importable."""

from __future__ import annotations

import os
import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow

REPO = Path(__file__).resolve().parents[1]
# What the extras bring (lerobot_dextac.extras), left out of the clean venv's dependencies, with their files.
OPTIONAL = ("rerun", "matplotlib", "mpl_toolkits", "pylab", "fastparquet", "dynamixel_sdk")
OURS = ("lerobot_robot_dextac", "lerobot_dextac", "__editable__")  # this environment's editable install

CHECK = """
import lerobot_dextac
assert lerobot_dextac.__file__.startswith({site!r}), lerobot_dextac.__file__
from lerobot.utils.import_utils import register_third_party_plugins
register_third_party_plugins()
from lerobot.robots.config import RobotConfig
from lerobot.teleoperators.config import TeleoperatorConfig
from lerobot.configs.policies import PreTrainedConfig
from lerobot.envs.configs import EnvConfig
assert "gex_dextac" in RobotConfig.get_known_choices() and "gex_kinesthetic" in TeleoperatorConfig.get_known_choices()
assert "dextac_act" in PreTrainedConfig.get_known_choices() and "dextac_syringe" in EnvConfig.get_known_choices()
from lerobot_dextac.recording.demos import record_size
summary = record_size(30, 1, {root!r}, "local/wheel_check", image_hw=(16, 16), max_frames=4)
assert summary["frames"] == 4, summary
from lerobot_dextac.experiments.suite import _config_dir
assert (_config_dir() / "dextac_act.yaml").is_file()
from lerobot_dextac.extras import require
try:
    require("rerun", "viz", "lerobot-dextac-viz")
except ImportError as err:
    assert "lerobot_robot_dextac[viz]" in str(err), err
else:
    raise AssertionError("rerun imported although not installed")
print("ok")
"""


def _run(cmd, env=None, **kw):
    if env is None:  # this process's environment, without a PYTHONPATH that would put another tree first
        env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    out = subprocess.run([str(c) for c in cmd], capture_output=True, text=True, timeout=600, env=env, **kw)
    assert out.returncode == 0, f"{cmd}\n{out.stdout[-2000:]}\n{out.stderr[-3000:]}"
    return out


def test_wheel_installs_in_a_clean_venv_and_runs_the_sim_without_extras(tmp_path):
    dist = tmp_path / "dist"
    # Offline: this environment's setuptools builds it (no build isolation, nothing downloads).
    _run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-w", dist, REPO])
    (wheel,) = dist.glob("lerobot_robot_dextac-*.whl")
    names = zipfile.ZipFile(wheel).namelist()
    for needed in ("lerobot_robot_dextac.py", "lerobot_dextac/sim/assets/scene_syringe.xml",
                   "lerobot_dextac/configs/policy/dextac_act.yaml", "lerobot_dextac/configs/robot/real.yaml"):
        assert needed in names, needed
    assert any(n.endswith(".dist-info/licenses/LICENSE") for n in names)
    assert not any(n.startswith("tests/") for n in names)

    venv = tmp_path / "venv"
    _run([sys.executable, "-m", "venv", "--without-pip", venv])
    py = venv / "bin" / "python"
    site = _run([py, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    _run([sys.executable, "-m", "pip", "--python", py, "install", "--no-deps", "--no-index", wheel])
    # Its dependencies come from this environment (offline), without the optional packages and without this
    # environment's editable install of the project: links to everything else, on the venv's path.
    ours = Path(
        _run([sys.executable, "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"]).stdout.strip()
    )
    deps = tmp_path / "dependencies"
    deps.mkdir()
    for entry in ours.iterdir():
        name = entry.name.lower()
        if entry.suffix != ".pth" and not name.startswith(OPTIONAL + OURS):
            (deps / entry.name).symlink_to(entry)
    (Path(site) / "zz_dependencies.pth").write_text(f"{deps}\n")
    env = {
        "PATH": f"{venv / 'bin'}:/usr/bin:/bin",
        "MUJOCO_GL": "egl",
        "HF_HUB_OFFLINE": "1",
        "HOME": str(tmp_path),
        "HF_LEROBOT_HOME": str(tmp_path / "lerobot_home"),
    }
    out = _run([py, "-c", CHECK.format(site=site, root=str(tmp_path / "ds"))], env=env, cwd=tmp_path)
    assert out.stdout.strip().endswith("ok")
    # LeRobot's own command finds the robot type through the installed plugin.
    help_text = _run([py, "-m", "lerobot.scripts.lerobot_record", "--help"], env=env, cwd=tmp_path).stdout
    assert "gex_dextac" in help_text
    # The wheel's console scripts are installed and start.
    assert "--dataset.root" in _run([venv / "bin" / "lerobot-dextac-demos", "--help"], env=env, cwd=tmp_path).stdout
