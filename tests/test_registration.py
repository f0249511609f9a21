"""The plugin is found by LeRobot's own discovery, registers every type, and stays cheap to import."""

import subprocess
import sys


def test_lerobot_discovery_registers_every_type():
    code = (
        "from lerobot.utils.import_utils import register_third_party_plugins\n"
        "register_third_party_plugins()\n"
        "from lerobot.robots.config import RobotConfig\n"
        "from lerobot.teleoperators.config import TeleoperatorConfig\n"
        "from lerobot.configs.policies import PreTrainedConfig\n"
        "from lerobot.envs.configs import EnvConfig\n"
        "import sys\n"
        "assert 'gex_dextac' in RobotConfig.get_known_choices()\n"
        "assert 'gex_kinesthetic' in TeleoperatorConfig.get_known_choices()\n"
        "assert {'dextac_act', 'dextac_replay'} <= set(PreTrainedConfig.get_known_choices())\n"
        "assert 'dextac_syringe' in EnvConfig.get_known_choices()\n"
        "heavy = [m for m in ('mujoco', 'pinocchio') if m in sys.modules]\n"
        "assert not heavy, heavy\n"
        "print('ok')\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert out.returncode == 0 and "ok" in out.stdout, out.stderr[-3000:]
    assert "cannot register" not in out.stderr, out.stderr[-3000:]
