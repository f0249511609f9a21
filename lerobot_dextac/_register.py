"""Imports each config module once so its draccus subclass registers. Each import is guarded so a
part that fails to import is reported by name instead of as a bare draccus 'invalid choice'."""

import importlib
import logging

_CONFIG_MODULES = (
    "lerobot_dextac.robots.gex_dextac.config_gex_dextac",
    "lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic",
    "lerobot_dextac.policies.dextac_act.configuration_dextac_act",
    "lerobot_dextac.envs.configs",
)

for _name in _CONFIG_MODULES:
    try:
        importlib.import_module(_name)
    except ModuleNotFoundError as err:
        if err.name != _name:  # a missing dependency, not a part that is not written yet
            logging.getLogger(__name__).error("lerobot_dextac: cannot register %s: %s", _name, err)
