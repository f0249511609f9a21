"""``dextac_syringe`` eval env. Importing the package registers the EnvConfig and the gym id only;
the MuJoCo env (:mod:`lerobot_dextac.envs.dextac_syringe_env`) loads when an env is made."""

from lerobot_dextac.envs.configs import GYM_ID, DextacSyringeEnvConfig

__all__ = ["GYM_ID", "DextacSyringeEnvConfig"]
