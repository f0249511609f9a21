"""gex_kinesthetic teleoperator: config, features, registry, errors without a (teaching) robot."""

from __future__ import annotations

import os

os.environ.setdefault("MUJOCO_GL", "egl")

import pytest
from lerobot.utils.errors import DeviceAlreadyConnectedError, DeviceNotConnectedError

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
        with pytest.raises(DeviceAlreadyConnectedError, match="already connected"):  # LeRobot's check
            t.connect()
        with pytest.raises(RuntimeError, match="no gex_dextac robot"):
            t.get_action()
    finally:
        t.disconnect()
    assert "k-reg" not in sim_backend.registered_worlds()
    with pytest.raises(DeviceNotConnectedError, match="not connected"):
        t.get_action()


def test_second_teleop_type_on_same_world_refused():
    sim_backend.attach_teleop("k-two", "keyboard")
    try:
        t = make("k-two")
        with pytest.raises(RuntimeError, match="keyboard"):
            t.connect()
    finally:
        sim_backend.detach_teleop("k-two")


@pytest.mark.parametrize("announced", [False, True])
def test_silent_episode_listener_is_reported(monkeypatch, caplog, announced):
    """Holding a finished demonstration with no lerobot-record announcement ever seen warns once (the
    log line it listens for may have changed); with announcements arriving it stays quiet."""
    import logging

    from lerobot_dextac.robots.gex_dextac import sim_backend

    monkeypatch.setattr(sim_backend, "_ANNOUNCEMENTS_SEEN", {"any": announced})
    monkeypatch.setattr(sim_backend, "SILENT_LISTENER_WARN_S", 0.5)
    backend = sim_backend.SimHandBackend(syringe_ml=30, seed=0, start="grasped", fixed_camera_hw=(24, 32),
                                         tactile_hw=(24, 32))
    backend.connect()
    try:
        with caplog.at_level(logging.WARNING, logger=sim_backend.logger.name):
            for _ in range(600):
                backend.teach_step()
                if backend.demo_finished() and backend.hold_count > 40:
                    break
        assert backend.demo_finished() and backend.hold_count > 40
        warned = [r for r in caplog.records if "Recording episode N" in r.getMessage()]
        assert len(warned) == (0 if announced else 1)
    finally:
        backend.disconnect()
