"""lerobot_dextac: the DexTac framework as a LeRobot plugin.

Importing this package only registers the plugin's config types with LeRobot's registries
(robot ``gex_dextac``, teleoperator ``gex_kinesthetic``, policy ``dextac_act``, env
``dextac_syringe``). MuJoCo, Pinocchio, OpenCV and the torch models load where they are used.
"""

import os

__version__ = "0.1.0"

# MuJoCo picks its OpenGL backend when it is first imported, and its default (GLFW) cannot open a
# context without a display: the robot, the demos, the benches and the env all render, so EGL is the
# default on a headless machine, set here before any of them imports MuJoCo. MUJOCO_GL wins if set.
if not os.environ.get("MUJOCO_GL") and not os.environ.get("DISPLAY"):
    os.environ["MUJOCO_GL"] = "egl"

from lerobot_dextac import _register  # noqa: F401,E402
