"""lerobot_dextac: the DexTac framework as a LeRobot plugin.

Importing this package only registers the plugin's config types with LeRobot's registries
(robot ``gex_dextac``, teleoperator ``gex_kinesthetic``, policy ``dextac_act``, env
``dextac_syringe``). MuJoCo, Pinocchio, OpenCV and the torch models load where they are used.
"""

__version__ = "0.1.0"

from lerobot_dextac import _register  # noqa: F401,E402
