"""The physics version names the physics: what is not physics leaves it alone, every physical figure moves it,
and every outcome record carries it."""

from __future__ import annotations

import pytest

from lerobot_dextac.sim import physics_version as pv
from lerobot_dextac.sim.world import SimConfig


def test_the_same_physics_has_one_version():
    base = pv.physics_version()
    assert len(base) == 12 and base == pv.physics_version(SimConfig())
    same = SimConfig(seed=1234, syringe_ml=60, start="grasped", mode="teaching", fixed_camera_hw=(48, 64),
                     render_images=False, teacher_variation=False, extra_syringe_offset_m=(0.003, 0.0, 0.0))
    assert pv.physics_version(same) == base


@pytest.mark.parametrize("field,value", [("thumb_rest_friction", 0.5), ("servo_kp_scale", 1.5),
                                         ("axis_tilt_deg", 20.0), ("max_episode_s", 10.0)])
def test_a_physics_field_changes_the_version(field, value):
    assert pv.physics_version(SimConfig(**{field: value})) != pv.physics_version()


def test_a_constant_or_the_scene_changes_the_version(monkeypatch):
    from lerobot_dextac.sim import scene
    from lerobot_dextac.tactile import biotip

    base = pv.physics_version()
    try:
        monkeypatch.setattr(biotip, "COP_MIN_FORCE_N", 0.02)
        pv._module_constants.cache_clear()
        assert pv.physics_version() != base
        monkeypatch.undo()
        pv._module_constants.cache_clear()
        assert pv.physics_version() == base
        original = scene.build_model

        def stiffer(*a, **k):
            model = original(*a, **k)
            model.opt.impratio = 10.0
            return model

        monkeypatch.setattr(scene, "build_model", stiffer)
        pv._models.cache_clear()
        assert pv.physics_version() != base
    finally:
        monkeypatch.undo()
        pv._module_constants.cache_clear()
        pv._models.cache_clear()
    assert pv.physics_version() == base


def test_outcome_records_carry_the_version():
    from lerobot_dextac.sim.world import DextacSim

    sim = DextacSim(SimConfig(seed=3, render_images=False))
    try:
        sim.step()
        assert sim.monitor.result().to_dict()["physics_version"] == pv.physics_version()
    finally:
        sim.close()
