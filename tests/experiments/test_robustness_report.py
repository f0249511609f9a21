"""The robustness tables read success and thumb slip from the outcome records, with Wilson intervals."""

from lerobot_dextac.experiments.robustness import AXES, robustness_figure, robustness_table, thumb_slipped
from lerobot_dextac.experiments.suite import POLICIES


def _rec(outcome, thumb_lost, version="v1"):
    return {"outcome": outcome, "physics_version": version,
            "lost_contact": {"thumb": thumb_lost, "index": False, "middle": False}}


def test_thumb_slip_is_the_lost_thumb_contact_or_an_old_records_reason():
    assert thumb_slipped(_rec("partial", True)) and not thumb_slipped(_rec("failure", False))
    assert thumb_slipped({"outcome": "partial", "reason": "thumb slipped off the plunger during the push"})
    assert not thumb_slipped({"outcome": "partial", "reason": "middle lost contact during the push"})


def test_table_rows_count_each_point_and_name_its_physics():
    axis = next(a for a in AXES if a.key == "lateral_mm")
    results = {}
    for p in POLICIES:
        results[(axis.key, p.key, 0)] = [_rec("success", False)] * 4
        # At 10 mm: 1 success of 4, and 3 thumb slips (each a partial).
        results[(axis.key, p.key, 10)] = [_rec("success", False)] + [_rec("partial", True)] * 3
    lines = robustness_table(axis, results, [0, 10])
    assert lines[0].startswith("| lateral_mm (mm) | physics |") and "DexTac thumb slip" in lines[0]
    nominal, moved = lines[2], lines[3]
    assert nominal.startswith("| 0 (nominal) | v1 |") and "4/4: 100.0 % [51.0, 100.0]" in nominal
    # 1 of 4: Wilson 95 % [4.6, 69.9] %; 3 of 4: [30.1, 95.4] %.
    assert moved.startswith("| 10 | v1 |") and moved.count("1/4: 25.0 % [4.6, 69.9]") == 3
    assert moved.count("3/4: 75.0 % [30.1, 95.4]") == 3


def test_a_run_part_way_shows_each_finished_point_and_names_what_is_missing(tmp_path):
    axis = next(a for a in AXES if a.key == "lateral_mm")
    results = {(axis.key, p.key, 0): [_rec("success", False)] * 4 for p in POLICIES}
    results[(axis.key, "dextac", 10)] = [_rec("partial", True)] * 4  # only DexTac's eval at 10 mm has run
    lines = robustness_table(axis, results, [0, 10])
    moved = lines[3]
    assert moved.startswith("| 10 | v1 |") and moved.count("not run") == 4  # w/o Tactile's and w/o CoP's cells
    assert moved.endswith("| 0/4: 0.0 % [0.0, 49.0] | 4/4: 100.0 % [51.0, 100.0] |")
    assert robustness_figure(axis, results, [0, 10], tmp_path) == "fig_robust_lateral_mm.png"
    assert (tmp_path / "fig_robust_lateral_mm.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
