"""``dextac_act``: DexTac's contact-aware ACT policy as a LeRobot plugin.

Only the config is imported eagerly (plugin registration must stay cheap); the torch model and the
processors load on first attribute access.
"""

from importlib import import_module

from .configuration_dextac_act import DextacActConfig, DextacFeatureError

_LAZY = {
    "DextacActPolicy": "modeling_dextac_act",
    "DextacActionScheduler": "modeling_dextac_act",
    "DextacAct": "modeling_dextac_act",
    "make_dextac_act_pre_post_processors": "processor_dextac_act",
    "DextacAbsoluteJointActionsStep": "processor_dextac_act",
}


def __getattr__(name: str):
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = ["DextacActConfig", "DextacFeatureError", *_LAZY]
