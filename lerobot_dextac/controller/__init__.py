"""DexTac tactile controller: Pinocchio fingertip kinematics (:mod:`.kinematics`) and the force/CoP
reference correction of eqs. 8-10 (:mod:`.tactile_controller`).

Nothing heavy is imported here, so ``import lerobot_dextac.controller`` stays cheap; Pinocchio and
MuJoCo load with the submodules.
"""

from __future__ import annotations

_LAZY = {
    "HandKinematics": "lerobot_dextac.controller.kinematics",
    "IKResult": "lerobot_dextac.controller.kinematics",
    "TactileController": "lerobot_dextac.controller.tactile_controller",
    "TactileControllerConfig": "lerobot_dextac.controller.config_tactile_controller",
    "ControllerStep": "lerobot_dextac.controller.tactile_controller",
    "CONTROLLER_MODES": "lerobot_dextac.controller.config_tactile_controller",
    "run_controller_bench": "lerobot_dextac.controller.bench",
}

__all__ = sorted(_LAZY)


def __getattr__(name: str):
    # Lazy re-exports: the submodule (and Pinocchio) loads on first use, not at package import.
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
