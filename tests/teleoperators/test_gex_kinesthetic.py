"""gex_kinesthetic teleoperator: config, features, registry, errors without a (teaching) robot."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest

import lerobot_dextac  # noqa: F401
from lerobot_dextac.features import ACTION_KEYS
from lerobot_dextac.robots.gex_dextac import sim_backend
from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig


def make(world_id="k-test", **kw):
    from lerobot.teleoperators import make_teleoperator_from_config

    return make_teleoperator_from_config(GexKinestheticConfig(world_id=world_id, **kw))


def test_registered_and_built_by_lerobot():
    from lerobot.teleoperators.config import TeleoperatorConfig

    assert TeleoperatorConfig.get_choice_class("gex_kinesthetic") is GexKinestheticConfig
    t = make()
    assert type(t).__name__ == "GexKinesthetic" and t.name == "gex_kinesthetic"
    assert list(t.action_features) == list(ACTION_KEYS) and t.feedback_features == {}
    assert t.is_calibrated and not t.is_connected


@pytest.mark.parametrize("kw,match", [({"hold_frames": -1}, "hold_frames"), ({"world_id": ""}, "world_id"),
                                      ({"new_demo_after_pause_s": -0.5}, "new_demo_after_pause_s")])
def test_config_rejects_bad_values(kw, match):
    with pytest.raises(ValueError, match=match):
        GexKinestheticConfig(**kw)


def test_connect_registers_and_disconnect_cleans_up():
    t = make("k-reg")
    t.connect()
    try:
        assert sim_backend.registered_worlds()["k-reg"].teleop_type == "gex_kinesthetic"
        with pytest.raises(RuntimeError, match="already connected"):
            t.connect()
        with pytest.raises(RuntimeError, match="no gex_dextac robot"):
            t.get_action()
    finally:
        t.disconnect()
    assert "k-reg" not in sim_backend.registered_worlds()
    with pytest.raises(RuntimeError, match="not connected"):
        t.get_action()


def test_second_teleop_type_on_same_world_refused():
    sim_backend.attach_teleop("k-two", "keyboard")
    try:
        t = make("k-two")
        with pytest.raises(RuntimeError, match="keyboard"):
            t.connect()
    finally:
        sim_backend.detach_teleop("k-two")
