import numpy as np
import pytest

from lerobot_dextac.sim.outcome import FAILURE, PARTIAL, SUCCESS, OutcomeMonitor
from lerobot_dextac.sim.teacher import ScriptedTeacher
from lerobot_dextac.sim.world import DextacSim, SimConfig


def _cfg(**kw):
    return SimConfig(**{"render_images": False, **kw})


@pytest.mark.parametrize("field,value,match", [
    ("start", "half", "unknown start 'half'"),
    ("mode", "torque", "unknown mode 'torque'"),
    ("syringe_ml", 45, "unknown syringe size 45"),
    ("tactile_hw", (4, 4), "tactile_hw must be"),
])
def test_bad_config(field, value, match):
    with pytest.raises(ValueError, match=match):
        DextacSim(_cfg(**{field: value}))


def test_teaching_mode_is_backdrivable_deployment_is_not():
    """A force on the fingertip moves the finger with the servos off, hardly with them on."""
    moved = {}
    for mode in ("teaching", "deployment"):
        sim = DextacSim(_cfg(mode=mode))
        q0 = sim.joint_positions()

        def push(s):
            s.data.xfrc_applied[s.tip_body["index"], :3] = [0.0, 0.0, 0.5]  # flexes the finger

        for _ in range(15):
            sim.step(q_target=q0 if mode == "deployment" else None, applied=push)
        moved[mode] = np.abs(sim.joint_positions() - q0)[3:7].max()  # the index finger
    assert moved["teaching"] > 0.1
    assert moved["deployment"] < 0.2 * moved["teaching"]


def test_deterministic_per_seed():
    def run(seed):
        sim = DextacSim(_cfg(mode="teaching", seed=seed))
        teacher = ScriptedTeacher(sim)
        for _ in range(80):
            sim.step(applied=teacher.apply)
        return sim.joint_positions(), sim.plunger_m

    a, b, c = run(1), run(1), run(2)
    np.testing.assert_array_equal(a[0], b[0])
    assert a[1] == b[1]
    assert not np.allclose(a[0], c[0])


def test_each_seed_is_taught_by_a_different_person_unless_variation_is_off():
    from lerobot_dextac.sim.teacher import TeacherStyle

    styles = [TeacherStyle.draw(seed) for seed in range(30)]
    assert TeacherStyle.draw(3) == styles[3]  # deterministic per seed
    assert len({s.push_speed_m_s for s in styles}) == 30 and len({s.thumb_offset_m for s in styles}) == 30
    for s in styles:
        assert 0.016 <= s.push_speed_m_s <= 0.030 and 4.5 <= s.max_push_n <= 7.0
        assert np.hypot(*s.thumb_offset_m) <= 0.0025 and abs(s.finger_offset_m) <= 0.0015
    varied = ScriptedTeacher(DextacSim(_cfg(mode="teaching", seed=3)))
    nominal = ScriptedTeacher(DextacSim(_cfg(mode="teaching", seed=3, teacher_variation=False)))
    assert varied.style == styles[3] and nominal.style == TeacherStyle()


def test_nan_command_is_rejected_and_instability_is_a_failure():
    sim = DextacSim(_cfg())
    with pytest.raises(ValueError, match="11 finite joint angles"):
        sim.step(q_target=np.full(11, np.nan))
    sim.data.qvel[:] = np.nan  # a blown-up state
    sim.step(q_target=sim.joint_positions())
    result = sim.monitor.result()
    assert result.outcome == FAILURE and "unstable" in result.reason
    assert sim.monitor.done


class _FakeSim:
    """Just what the outcome monitor reads, to drive it through hand-written histories."""

    def __init__(self):
        from lerobot_dextac.sim.syringe import syringe_spec

        self.spec = syringe_spec(30)
        self.unstable_reason = ""
        self.plunger_m = 0.0
        self.rail_m = 0.0
        self.t_s = 0.0
        self.touch = {"thumb": True, "index": True, "middle": True}
        self.thumb_contact_m = 0.0  # where the thumb's contact point sits, m from the plunger axis

    def thumb_rest_contact_offset_m(self):
        return self.thumb_contact_m if self.touch["thumb"] else None

    def pad_touches(self):
        return {f: ({1} if t else set()) for f, t in self.touch.items()}


def _run(history):
    sim = _FakeSim()
    mon = OutcomeMonitor(sim)
    for plunger, rail, touch in history:
        sim.plunger_m, sim.rail_m = plunger, rail
        sim.thumb_contact_m = touch.pop("thumb_at_m", 0.0)
        sim.touch.update(touch)
        sim.t_s += 1 / 30
        mon.update()
    return mon.result()


def test_outcome_classifier():
    stroke = _FakeSim().spec.stroke_m
    push = [(stroke * k / 30, 0.0, {}) for k in range(31)] + [(stroke, 0.0, {})] * 5
    assert _run(push).outcome == SUCCESS
    assert _run([(0.001, 0.0, {})] * 50).outcome == FAILURE  # never actuated
    assert "slipped from the grasp" in _run([(0.003, 0.004 * k, {}) for k in range(5)]).reason
    half = [(stroke * k / 60, 0.0, {}) for k in range(31)]
    assert _run(half).outcome == PARTIAL
    slip = push[:10] + [(stroke * 0.4, 0.0, {"thumb": False})] * 10
    r = _run(slip)
    assert r.outcome == PARTIAL and "thumb slipped" in r.reason
    assert r.decided_by.startswith("the thumb's pad left the thumb rest")
    assert _run(push).decided_by.startswith("plunger reached its stop at")
    assert len(_run(push).thumb_contact_offset_mm) == len(push)


def test_thumb_at_the_rest_edge_slips_and_a_full_push_off_centre_succeeds():
    """The rule reads the thumb's contact point on the rest: anywhere inside the rim a push to the stop
    is a success; a contact point at the rim for the lost-contact time is the thumb rolling off."""
    spec = _FakeSim().spec
    stroke, rim = spec.stroke_m, spec.rest_radius_m
    off_centre = [(stroke * k / 30, 0.0, {"thumb_at_m": rim - 0.0015}) for k in range(31)] + [(stroke, 0.0, {})] * 5
    r = _run(off_centre)
    assert r.outcome == SUCCESS and r.thumb_max_offset_mm == pytest.approx(1000 * (rim - 0.0015))
    at_edge = [(stroke * k / 60, 0.0, {"thumb_at_m": rim - 0.0002}) for k in range(20)]
    r = _run(at_edge)
    assert r.outcome == PARTIAL and "thumb slipped" in r.reason


def test_simulated_servos_give_the_torque_of_their_goal_current():
    """Torque ceiling = XL330 torque constant (0.52 N·m stall at 1.47 A) x goal current."""
    from lerobot_dextac.servo import ServoSettings

    for goal_ma in (300, 800):
        sim = DextacSim(_cfg(servo=ServoSettings(goal_current_ma=goal_ma)))
        limit = sim.model.actuator_forcerange[sim._act]
        np.testing.assert_allclose(limit[:, 1], 0.52 / 1.47 * goal_ma / 1000, rtol=1e-12)
        np.testing.assert_allclose(limit[:, 0], -limit[:, 1])


def test_tactile_is_one_frame_per_step_and_images_stay_out_of_it():
    """The controller and the observation read the same BioTip frame; images go to the state only."""
    sim = DextacSim(SimConfig(syringe_ml=30, seed=3, start="grasped", tactile_hw=(48, 64)))
    sim.step(q_target=sim.joint_positions())
    first = sim.tactile()
    state = sim.read_state()
    assert state.fingertips["thumb"].images["left"].shape == (48, 64, 3)
    again = sim.tactile()
    assert again["thumb"].images == {} and again["thumb"] is first["thumb"]
    sim.step(q_target=sim.joint_positions())
    assert sim.tactile()["thumb"] is not first["thumb"]  # a new step, a new frame
    sim.close()


@pytest.mark.parametrize("size_ml", [20, 60])
def test_taught_fingers_press_the_flange_within_its_width(size_ml):
    """Index and middle push the flange itself during the taught push (MuJoCo's contacts), beside the
    barrel and at most the flange's half-width off its axis (on the sourced flanges, at the edge)."""
    sim = DextacSim(_cfg(syringe_ml=size_ml, seed=3, mode="teaching"))
    teacher = ScriptedTeacher(sim)
    flange = sim.model.geom("flange").id
    syringe = sim.model.body("syringe").id
    off_axis_m = {"index": [], "middle": []}
    while sim.n_steps < 450 and not sim.monitor.done:
        sim.step(applied=teacher.apply)
        if teacher.phase() != "push":
            continue
        rot = sim.data.xmat[syringe].reshape(3, 3)
        for f in off_axis_m:
            for c in sim.contacts()[f]:
                if c.geom == flange:
                    off_axis_m[f].append(abs((c.point_m - sim.data.xpos[syringe]) @ rot[:, 0]))
    assert sim.monitor.result().outcome == SUCCESS
    half_width = sim.spec.flange_half_width_m
    for f, offsets in off_axis_m.items():
        assert len(offsets) > 10, f"{f} never pressed the flange during the push"
        assert max(offsets) <= half_width + 1e-4, (f, max(offsets), half_width)
        assert min(offsets) > sim.spec.barrel_outer_radius_m, (f, min(offsets))  # beside the barrel
    sim.close()
