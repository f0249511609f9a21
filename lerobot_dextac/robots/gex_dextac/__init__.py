"""GX11 + BioTip robot ``gex_dextac``. The config imports eagerly (cheap); the robot class, which pulls
in LeRobot's Robot base and the backends, loads on first attribute access."""

from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig

__all__ = ["GexDextacConfig", "GexDextac"]


def __getattr__(name):
    if name == "GexDextac":
        from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac

        return GexDextac
    raise AttributeError(name)
