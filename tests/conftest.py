"""Test-wide settings: headless MuJoCo rendering and no network, before anything imports MuJoCo or the Hub."""

import os

os.environ.setdefault("MUJOCO_GL", "egl")
os.environ.setdefault("HF_HUB_OFFLINE", "1")

# LeRobot's home (calibrations, the robot's marker logs) in a fresh folder per test session, never the user's.
if "HF_LEROBOT_HOME" not in os.environ:
    import atexit
    import shutil
    import tempfile

    os.environ["HF_LEROBOT_HOME"] = tempfile.mkdtemp(prefix="lerobot_home_")
    atexit.register(shutil.rmtree, os.environ["HF_LEROBOT_HOME"], ignore_errors=True)


def pytest_collection_modifyitems(config, items):
    """The tests marked ``first`` run before the rest: under pytest-xdist the longest test then starts at once
    instead of finishing last while the other worker idles."""
    items.sort(key=lambda item: item.get_closest_marker("first") is None)  # stable: the rest keep their order
