"""``gex_kinesthetic``: hand-by-hand teaching of the GX11 (the person moves the backdrivable hand)."""

from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig

__all__ = ["GexKinestheticConfig", "GexKinesthetic"]


def __getattr__(name):
    if name == "GexKinesthetic":
        from lerobot_dextac.teleoperators.gex_kinesthetic.gex_kinesthetic import GexKinesthetic

        return GexKinesthetic
    raise AttributeError(name)
