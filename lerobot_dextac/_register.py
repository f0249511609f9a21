"""Imports each config module once so its draccus subclass registers with LeRobot. A part that fails to
import is logged by name (and the others still register) instead of surfacing later as a bare draccus
'invalid choice'."""

import importlib
import logging

_CONFIG_MODULES = (
    "lerobot_dextac.robots.gex_dextac.config_gex_dextac",
    "lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic",
    "lerobot_dextac.policies.dextac_act.configuration_dextac_act",
    "lerobot_dextac.policies.dextac_replay.configuration_dextac_replay",
    "lerobot_dextac.envs.configs",
)

for _name in _CONFIG_MODULES:
    try:
        importlib.import_module(_name)
    except Exception as err:  # noqa: BLE001  (report every failure, register what we can)
        logging.getLogger(__name__).error("lerobot_dextac: cannot register %s: %r", _name, err)



# Stock lerobot-rollout imports LeRobot's rollout before the plugins: wrap its build_rollout_context for
# gex_dextac / dextac_act (lerobot_compat/rollout.py). Nothing is imported unless LeRobot's rollout already is;
# the robot's and the policy's configs do the same when parsed (in-process callers that imported us first).
from lerobot_dextac.lerobot_compat.rollout import install_rollout_support  # noqa: E402

install_rollout_support()

# Stock lerobot-record imports its script before the plugins: let the robot's array features (marker clouds)
# through its feature folding and frame building (lerobot_compat/recording.py); nothing if it is not loaded.
from lerobot_dextac.lerobot_compat.recording import install_record_array_features  # noqa: E402

install_record_array_features()
