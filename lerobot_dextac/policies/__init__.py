"""Policies of lerobot_dextac (``dextac_act``). Submodules load lazily: importing this is cheap."""
