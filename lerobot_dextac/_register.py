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
