"""The shared task settings and their one checking helper: bad values are named with what is allowed."""

from __future__ import annotations

import numpy as np
import pytest

from lerobot_dextac.task_settings import START_MODES, SYRINGE_SIZES_ML, check_choice, check_image_hw


def test_image_sizes_in_range_pass_as_ints():
    assert check_image_hw("hw", (96, 128)) == (96, 128)
    assert check_image_hw("hw", [np.int64(480), np.int32(640)]) == (480, 640)


@pytest.mark.parametrize("hw", [(4, 4), (96, 4096), (96.0, 128), "96x128", (True, 128), (96,), None])
def test_bad_image_sizes_are_named(hw):
    with pytest.raises(ValueError, match=r"tactile_hw must be \(height, width\) integers in \[8, 2048\] pixels, got"):
        check_image_hw("tactile_hw", hw)


def test_choices_name_the_value_and_what_is_allowed():
    check_choice("start", "grasped", START_MODES)
    with pytest.raises(ValueError, match=r"unknown start 'half'; allowed: \['open', 'grasped'\]"):
        check_choice("start", "half", START_MODES)


def test_the_simulation_models_every_size():
    from lerobot_dextac.sim.syringe import SYRINGES

    assert tuple(SYRINGES) == SYRINGE_SIZES_ML == (20, 30, 50, 60)
