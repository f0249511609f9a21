"""MuJoCo's friction settings, validated on the task's own contact (pad on thumb rest): the scene's settings
stick below atan(mu), slide within 1 degree above it, and do not creep; MuJoCo's defaults fail."""

from __future__ import annotations

import pytest

from lerobot_dextac.sim.contact_check import (
    CREEP_LIMIT_MM,
    MUJOCO_DEFAULTS,
    ContactSettings,
    check_contact,
    markdown_table,
    scene_contact_settings,
)


def test_the_scene_runs_elliptic_friction_without_creep():
    assert scene_contact_settings() == ContactSettings(cone="elliptic", impratio=1000.0, noslip_iterations=0)


@pytest.mark.parametrize("friction", [0.5, 0.7, 1.0])  # the press-friction range of the robustness sweep
def test_scene_settings_stick_below_the_limit_slide_above_and_do_not_creep(friction):
    c = check_contact(scene_contact_settings(), friction)
    assert c.limit_deg - 0.5 <= c.onset_deg <= c.limit_deg + 1.0, c.to_dict()
    assert c.slid_before_limit_mm < 0.1, c.to_dict()
    assert c.creep_mm < CREEP_LIMIT_MM, c.to_dict()
    assert c.passes


def test_mujoco_defaults_slide_early_and_creep():
    """The pyramidal cone at impratio 1: the pad slides degrees below atan(mu) and creeps far at 80 %."""
    c = check_contact(MUJOCO_DEFAULTS)
    assert c.onset_deg < c.limit_deg - 2.0
    assert c.creep_mm > 100 * CREEP_LIMIT_MM
    assert not c.passes
    assert "| no |" in markdown_table([c])


def test_creep_falls_with_impratio():
    creep = [check_contact(ContactSettings("elliptic", r, 0)).creep_mm for r in (10.0, 100.0, 1000.0)]
    assert creep[0] > 5 * creep[1] > 25 * creep[2]


def test_bad_friction_is_refused():
    with pytest.raises(ValueError, match=r"friction must be a friction coefficient in \[0.05, 2.0\]"):
        check_contact(scene_contact_settings(), friction=-1.0)


def test_cli_flags(tmp_path, capsys):
    """python -m lerobot_dextac.sim.contact_check --friction=MU --json=FILE; a bad value exits naming it."""
    import json

    from lerobot_dextac.sim.contact_check import main

    assert main(["--friction=0.7", f"--json={tmp_path / 'rows.json'}"]) == 0
    assert "(the scene)" in capsys.readouterr().out
    rows = json.loads((tmp_path / "rows.json").read_text())
    assert rows and all(r["friction"] == 0.7 for r in rows)
    prog = r"python -m lerobot_dextac\.sim\.contact_check"
    with pytest.raises(SystemExit, match=rf"^{prog}: --friction must be a friction coefficient in \[0.05, 2.0\]"):
        main(["--friction=-1"])
    with pytest.raises(SystemExit, match=rf"(?s)^{prog}: `friction`: .*'slippery'"):
        main(["--friction=slippery"])
