"""Optional dependencies: which pip extra brings which module, and the error that names the extra.

The default install is the simulated hand (MuJoCo, Pinocchio, OpenCV, LeRobot's datasets and training);
the real hand, the viewer, the experiments' figures and parquet salvage are extras.
"""

from __future__ import annotations

import importlib

DISTRIBUTION = "lerobot_robot_dextac"
EXTRAS: dict[str, tuple[str, ...]] = {
    "real": ("dynamixel_sdk",),  # the GX11's Dynamixel bus (LeRobot's dynamixel extra)
    "viz": ("rerun",),  # lerobot-dextac-viz and the tactile views of --display_data
    "experiments": ("matplotlib",),  # the experiments report's figures
    "repair": ("fastparquet",),  # lerobot-dextac-repair of a parquet file a killed recording left without footer
}


def require(module: str, extra: str, what: str):
    """Import ``module`` for ``what``, or raise an ImportError that names the extra to install."""
    if extra not in EXTRAS or module not in EXTRAS[extra]:
        raise ValueError(f"{module!r} is not listed under extra {extra!r}; extras: {EXTRAS}")
    try:
        return importlib.import_module(module)
    except ImportError as err:
        raise ImportError(f"{what} needs the {module!r} package, which the default install leaves out: "
                          f"pip install '{DISTRIBUTION}[{extra}]'") from err
