"""Tactile controller (eqs. 8-10): each term on its own, clamps, fallbacks and bad inputs."""

from __future__ import annotations

import dataclasses
import logging

import mujoco
import numpy as np
import pytest

from lerobot_dextac.controller.bench import run_controller_bench
from lerobot_dextac.controller.config_tactile_controller import (
    ESTIMATED_FINGER_KP_SCALE,
)
from lerobot_dextac.controller.kinematics import SENSOR_SITES, HandKinematics
from lerobot_dextac.controller.tactile_controller import (
    CONTROLLER_MODES,
    TactileController,
    TactileControllerConfig,
)
from lerobot_dextac.features import FINGERS, N_JOINTS
from lerobot_dextac.tactile.biotip import COP_MIN_FORCE_N


@pytest.fixture(scope="module")
def kin() -> HandKinematics:
    return HandKinematics()


def make(kin, **kw) -> TactileController:
    """A controller with the model's servo gain (the equations' tests); the estimate has its own test."""
    kw.setdefault("finger_kp_scale", None)
    return TactileController(TactileControllerConfig(**kw), kinematics=kin)


# A flexed, grasp-like pose well inside the limits and away from singularities.
Q_GRASP = np.array([0.8, 0.6, 0.6, 0.5, 0.1, 0.7, 0.6, 0.5, -0.1, 0.7, 0.6])


def action(q_d, f_d=(0.0, 0.0, 0.0), c_d=((0.0, 0.0),) * 3):
    return np.concatenate([q_d, np.asarray(f_d, float), np.asarray(c_d, float).reshape(6)])


def in_contact_readings(force=2.0, cop=((0.0, 0.0),) * 3):
    return np.full(3, force), np.asarray(cop, float)


def test_position_mode_ignores_force_and_cop(kin):
    ctrl = make(kin, mode="position")
    q_d = Q_GRASP + 0.02
    a = action(q_d, (3.0, 4.0, 5.0), ((2, -1), (1, 1), (-3, 0)))
    out = ctrl.step(Q_GRASP, a, *in_contact_readings(cop=((0, 0),) * 3))
    np.testing.assert_array_equal(out.q_target, kin.clip(q_d))
    np.testing.assert_array_equal(out.x_f, out.x_p)
    np.testing.assert_array_equal(out.x_r, out.x_p)
    np.testing.assert_allclose(out.x_p, kin.fk(q_d)[0])
    assert out.finger_modes == ("position",) * 3 and not out.fallback


def test_force_term_moves_along_outward_normal_by_f_over_k(kin):
    k = 400.0
    ctrl = make(kin, mode="force", stiffness_n_per_m=k)
    f_d = np.array([1.0, 2.0, 3.0])
    out = ctrl.step(Q_GRASP, action(Q_GRASP, f_d, ((3, 3),) * 3), *in_contact_readings(cop=((0, 0),) * 3))
    normals = kin.fk(Q_GRASP)[1][:, :, 2]
    for i in range(3):
        np.testing.assert_allclose(out.x_f[i] - out.x_p[i], normals[i] * f_d[i] / k, atol=1e-12)
    np.testing.assert_array_equal(out.x_r, out.x_f)  # no CoP term in force mode
    np.testing.assert_allclose(kin.fk(out.q_target)[0], out.x_r, atol=2e-5)  # IK reached it
    np.testing.assert_allclose(out.force_error, f_d - 2.0)
    np.testing.assert_array_equal(out.stiffness_n_per_m, k)
    assert out.finger_modes == ("force",) * 3


def test_force_term_identified_stiffness(kin):
    ctrl = make(kin, mode="force")  # K from the MJCF kp via the Jacobian
    f_d = np.array([0.5, 1.0, 1.0])
    out = ctrl.step(Q_GRASP, action(Q_GRASP, f_d), *in_contact_readings())
    normals = kin.fk(Q_GRASP)[1][:, :, 2]
    for i, f in enumerate(FINGERS):
        k = kin.normal_stiffness(Q_GRASP, f)
        assert out.stiffness_n_per_m[i] == pytest.approx(k, rel=1e-12)
        np.testing.assert_allclose(out.x_f[i] - out.x_p[i], normals[i] * f_d[i] / k, atol=1e-12)
    # A stiffer servo needs less extra depth for the same force.
    stiff = make(kin, mode="force", joint_kp_nm_per_rad=4.0 * float(kin.joint_kp_nm_per_rad[0]))
    out4 = stiff.step(Q_GRASP, action(Q_GRASP, f_d), *in_contact_readings())
    np.testing.assert_allclose(out4.stiffness_n_per_m, 4.0 * out.stiffness_n_per_m, rtol=1e-9)


def test_estimated_stiffness_scales_k_per_finger(kin):
    """By default K comes from the estimated servo stiffness: each finger's K is its estimate times the
    model's, so eq. 9 pushes 1/scale deeper for the same F_d."""
    f_d = np.array([0.5, 1.0, 1.0])
    exact = make(kin, mode="force").step(Q_GRASP, action(Q_GRASP, f_d), *in_contact_readings())
    default_cfg = TactileControllerConfig(mode="force")
    assert default_cfg.finger_kp_scale == ESTIMATED_FINGER_KP_SCALE
    est = TactileController(default_cfg, kinematics=kin).step(Q_GRASP, action(Q_GRASP, f_d), *in_contact_readings())
    np.testing.assert_allclose(est.stiffness_n_per_m, exact.stiffness_n_per_m * np.array(ESTIMATED_FINGER_KP_SCALE),
                               rtol=1e-9)
    depth = np.linalg.norm(est.x_f - est.x_p, axis=1)
    np.testing.assert_allclose(
        depth * np.array(ESTIMATED_FINGER_KP_SCALE), np.linalg.norm(exact.x_f - exact.x_p, axis=1), rtol=1e-9
    )
    with pytest.raises(ValueError, match="finger_kp_scale"):
        TactileControllerConfig(finger_kp_scale=(1.0, 0.0, 1.0))
    with pytest.raises(ValueError, match="3 values"):
        TactileControllerConfig(finger_kp_scale=(1.0, 1.0))


def test_force_term_produces_the_force_in_mujoco(kin):
    """Eq. 9 end to end: command q_target in MuJoCo and hold the fingertip at x_p with an external
    reaction (the object): the servo then pushes with F_d. Equivalently, under a reaction of F_d
    along −n the fingertip settles at x_p. Checks the sign (+z presses) and K together."""
    model = mujoco.MjModel.from_xml_path(str(kin.mjcf_path))
    model.opt.gravity[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    data = mujoco.MjData(model)
    f_d = np.array([0.2, 0.3, 0.3])  # N, small enough for the linear spring model
    out = make(kin, mode="force").step(Q_GRASP, action(Q_GRASP, f_d), *in_contact_readings())
    normals = kin.fk(Q_GRASP)[1][:, :, 2]
    data.qpos[:] = out.q_target
    data.ctrl[:] = out.q_target
    sites = [model.site(SENSOR_SITES[f]).id for f in FINGERS]
    bodies = [model.body(f"{f}_tip").id for f in FINGERS]
    for _ in range(1500):
        mujoco.mj_kinematics(model, data)
        data.qfrc_applied[:] = 0.0
        for i in range(3):  # the object's reaction on the gel: along −n
            point = data.site_xpos[sites[i]].copy()
            mujoco.mj_applyFT(model, data, -f_d[i] * normals[i], np.zeros(3), point, bodies[i], data.qfrc_applied)
        mujoco.mj_step(model, data)
    mujoco.mj_kinematics(model, data)
    for i in range(3):
        depth = np.linalg.norm(out.x_f[i] - out.x_p[i])
        settled = data.site_xpos[sites[i]]
        # Along the normal it sits back at x_p (to 10 % of the commanded extra depth).
        assert abs(np.dot(settled - out.x_p[i], normals[i])) < 0.1 * depth, FINGERS[i]


def test_cop_term_moves_tangentially_by_p_times_error(kin):
    gain = 0.5
    ctrl = make(kin, mode="force_cop", cop_gain=gain)
    c_d = np.array([[2.0, -1.0], [0.5, 1.5], [-1.0, 0.0]])
    c_t = np.array([[0.0, 0.0], [1.0, 1.0], [0.5, -0.5]])
    out = ctrl.step(Q_GRASP, action(Q_GRASP, (1.0, 1.0, 1.0), c_d), np.full(3, 1.0), c_t)
    rot = kin.fk(Q_GRASP)[1]
    for i in range(3):
        expected = rot[i][:, :2] @ (-gain * (c_d[i] - c_t[i]) * 1e-3)
        np.testing.assert_allclose(out.x_r[i] - out.x_f[i], expected, atol=1e-12)
        assert abs(np.dot(out.x_r[i] - out.x_f[i], rot[i][:, 2])) < 1e-12  # tangent plane only
    np.testing.assert_allclose(out.cop_error, c_d - c_t)
    np.testing.assert_allclose(kin.fk(out.q_target)[0], out.x_r, atol=2e-5)
    assert out.in_contact.all() and out.finger_modes == ("force_cop",) * 3


def test_cop_sign_brings_contact_to_c_d(kin):
    """Sign convention: a world-fixed contact point at C_t, seen from the corrected fingertip frame
    (same axes, origin at x_r), sits at C_t + g·(C_d − C_t); with g = 1 exactly at C_d."""
    ctrl = make(kin, mode="force_cop", cop_gain=1.0, max_tangential_correction_m=1.0)
    c_d = np.array([[3.0, -2.0], [1.0, 2.0], [-2.0, 1.0]])
    c_t = np.zeros((3, 2))
    out = ctrl.step(Q_GRASP, action(Q_GRASP, (1.0, 1.0, 1.0), c_d), np.full(3, 1.0), c_t)
    rot = kin.fk(Q_GRASP)[1]
    for i in range(3):
        contact = out.x_f[i] + rot[i][:, :2] @ (c_t[i] * 1e-3)
        seen_mm = rot[i][:, :2].T @ (contact - out.x_r[i]) * 1e3
        np.testing.assert_allclose(seen_mm, c_d[i], atol=1e-9)


def test_cop_term_only_in_contact(kin):
    ctrl = make(kin, mode="force_cop", contact_force_threshold_n=0.3)
    a = action(Q_GRASP, (1.0, 1.0, 1.0), ((3, 3),) * 3)
    out = ctrl.step(Q_GRASP, a, np.array([0.1, 0.5, 0.0]), np.zeros((3, 2)))
    assert out.in_contact.tolist() == [False, True, False]
    np.testing.assert_array_equal(out.x_r[0], out.x_f[0])
    np.testing.assert_array_equal(out.x_r[2], out.x_f[2])
    assert np.linalg.norm(out.x_r[1] - out.x_f[1]) > 1e-3


def test_zero_targets_out_of_contact_equal_position_mode(kin):
    q_d = Q_GRASP - 0.03
    ref = make(kin, mode="position").step(Q_GRASP, action(q_d), np.zeros(3), np.zeros((3, 2)))
    out = make(kin, mode="force_cop").step(Q_GRASP, action(q_d), np.zeros(3), np.full((3, 2), 2.0))
    np.testing.assert_array_equal(out.q_target, ref.q_target)


def test_clamps(kin):
    # Force: F_d clipped to max_force_n, then the depth clipped to max_normal_correction_m.
    out = make(kin, mode="force", stiffness_n_per_m=1000.0, max_force_n=5.0).step(
        Q_GRASP, action(Q_GRASP, (100.0, -3.0, 2.0)), *in_contact_readings()
    )
    depth = np.linalg.norm(out.x_f - out.x_p, axis=1)
    np.testing.assert_allclose(depth, [5.0 / 1000.0, 0.0, 2.0 / 1000.0], atol=1e-12)  # negative F_d -> no pull
    out = make(kin, mode="force", stiffness_n_per_m=100.0, max_normal_correction_m=0.004).step(
        Q_GRASP, action(Q_GRASP, (5.0, 5.0, 0.2)), *in_contact_readings()
    )
    np.testing.assert_allclose(np.linalg.norm(out.x_f - out.x_p, axis=1), [0.004, 0.004, 0.002], atol=1e-12)
    # CoP: the tangential shift is capped.
    out = make(kin, mode="force_cop", cop_gain=1.0, max_tangential_correction_m=0.002).step(
        Q_GRASP, action(Q_GRASP, (1.0, 1.0, 1.0), ((30, 40),) * 3), np.full(3, 1.0), np.zeros((3, 2))
    )
    np.testing.assert_allclose(np.linalg.norm(out.x_r - out.x_f, axis=1), 0.002, atol=1e-12)


def test_cop_term_skips_a_c_d_taught_without_contact(kin):
    """A C_d whose F_d is below the CoP floor (tactile.biotip.cop_is_valid) is the defined no-contact CoP, not a
    place to move the contact to: eq. 10 leaves the fingertip where eq. 9 put it."""
    ctrl = make(kin, mode="force_cop", cop_gain=1.0)
    f_d = (0.0, COP_MIN_FORCE_N * 0.5, COP_MIN_FORCE_N)
    out = ctrl.step(Q_GRASP, action(Q_GRASP, f_d, ((3, -2),) * 3), np.full(3, 1.0), np.zeros((3, 2)))
    assert out.in_contact.all()
    np.testing.assert_array_equal(out.x_r[:2], out.x_f[:2])
    assert np.linalg.norm(out.x_r[2] - out.x_f[2]) > 1e-3  # at the floor the CoP counts


def test_unknown_mode_names_value_and_allowed():
    with pytest.raises(ValueError, match=r"'pressure'.*position, force, force_cop"):
        TactileControllerConfig(mode="pressure")
    cfg = TactileControllerConfig()
    cfg.mode = "impedance"  # changed after construction: caught when the controller is built
    with pytest.raises(ValueError, match=r"'impedance'"):
        TactileController(cfg)
    assert CONTROLLER_MODES == ("position", "force", "force_cop")


@pytest.mark.parametrize(
    ("field", "value"),
    [
        ("cop_gain", -0.5),
        ("max_force_n", 0.0),
        ("stiffness_n_per_m", -1.0),
        ("ik_max_iters", 0),
        ("ik_tol_m", float("nan")),
    ],
)
def test_bad_config_values(field, value):
    with pytest.raises(ValueError, match=field):
        TactileControllerConfig(**{field: value})


def test_config_is_draccus_friendly():
    import draccus

    cfg = draccus.parse(TactileControllerConfig, args=["--mode=force", "--stiffness_n_per_m=300", "--cop_gain=0.2"])
    assert (cfg.mode, cfg.stiffness_n_per_m, cfg.cop_gain) == ("force", 300.0, 0.2)
    assert all(f.default is not dataclasses.MISSING for f in dataclasses.fields(TactileControllerConfig))


def test_nan_readings_fall_back_to_position_for_that_finger(kin, caplog):
    ctrl = make(kin, mode="force_cop")
    q_d = Q_GRASP + 0.01
    a = action(q_d, (2.0, 2.0, 2.0), ((1, 1),) * 3)
    force = np.array([np.nan, 1.0, 1.0])
    cop = np.array([[0.0, 0.0], [np.nan, 0.0], [0.0, 0.0]])
    with caplog.at_level(logging.WARNING):
        out = ctrl.step(Q_GRASP, a, force, cop)
    assert out.finger_modes == ("position", "position", "force_cop")
    assert set(out.fallback) == {"thumb", "index"}
    assert "force reading" in out.fallback["thumb"] and "CoP reading" in out.fallback["index"]
    for f in ("thumb", "index"):
        idx = kin.finger_joint_idx[f]
        np.testing.assert_array_equal(out.q_target[idx], kin.clip(q_d)[idx])
    assert np.all(np.isfinite(out.q_target))
    assert np.isnan(out.force_error[0]) and np.isnan(out.cop_error[1, 0])  # unknown, not faked
    assert sum("tactile controller" in r.message for r in caplog.records) == 2
    # The same fault on the next step is not logged again.
    caplog.clear()
    with caplog.at_level(logging.WARNING):
        ctrl.step(Q_GRASP, a, np.array([np.nan, 1.0, 1.0]), cop)
    assert not caplog.records
    # Missing sensors altogether.
    out = ctrl.step(Q_GRASP, a, None, None)
    assert out.finger_modes == ("position",) * 3
    np.testing.assert_array_equal(out.q_target, kin.clip(q_d))


def test_nan_policy_outputs(kin):
    ctrl = make(kin, mode="force_cop")
    a = action(Q_GRASP + 0.02, (1.0, np.nan, 1.0), ((0, 0), (0, 0), (np.nan, 0)))
    a[0] = np.nan  # thumb joint target lost
    q_t = Q_GRASP.copy()
    out = ctrl.step(q_t, a, np.full(3, 1.0), np.zeros((3, 2)))
    assert out.finger_modes == ("hold", "position", "position")
    idx = kin.finger_joint_idx["thumb"]
    np.testing.assert_array_equal(out.q_target[idx], q_t[idx])
    # Measured joints lost as well: still finite and inside the limits.
    out = ctrl.step(np.full(N_JOINTS, np.nan), np.full(20, np.nan), None, None)
    assert np.all(np.isfinite(out.q_target))
    assert np.all(out.q_target >= kin.lower) and np.all(out.q_target <= kin.upper)


def test_unreachable_target_holds_current_joints(kin, caplog):
    # A very soft K turns 10 N into a 0.5 m push: far outside the workspace.
    ctrl = make(kin, mode="force", stiffness_n_per_m=1.0, max_normal_correction_m=0.5)
    q_t = Q_GRASP - 0.05
    with caplog.at_level(logging.WARNING):
        out = ctrl.step(q_t, action(Q_GRASP, (0.0, 10.0, 0.0)), np.zeros(3), np.zeros((3, 2)))
    assert out.finger_modes == ("force", "hold", "force")
    assert "out of reach" in out.fallback["index"]
    idx = kin.finger_joint_idx["index"]
    np.testing.assert_array_equal(out.q_target[idx], q_t[idx])
    assert out.ik_residual_m[1] > 0.1
    assert any("index" in r.message and "out of reach" in r.message for r in caplog.records)


def test_output_always_within_limits(kin):
    rng = np.random.default_rng(11)
    ctrls = [make(kin, mode=m) for m in CONTROLLER_MODES]
    for _ in range(60):
        ctrl = ctrls[rng.integers(3)]
        q_t = rng.uniform(kin.lower - 0.5, kin.upper + 0.5)
        a = np.concatenate([rng.uniform(-3.5, 3.5, N_JOINTS), rng.uniform(-5, 30, 3), rng.uniform(-20, 20, 6)])
        force = rng.uniform(-1, 10, 3)
        cop = rng.uniform(-12, 12, (3, 2))
        for arr in (a, force, cop):
            arr.reshape(-1)[rng.random(arr.size) < 0.05] = np.nan
        out = ctrl.step(q_t, a, force, cop)
        assert np.all(np.isfinite(out.q_target))
        assert np.all(out.q_target >= kin.lower) and np.all(out.q_target <= kin.upper)
        assert np.all(np.isfinite(out.x_p)) and np.all(np.isfinite(out.x_r))


def test_bad_shapes(kin):
    ctrl = make(kin)
    with pytest.raises(ValueError, match=r"action must have shape \(20,\)"):
        ctrl.step(Q_GRASP, np.zeros(11), np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(ValueError, match=r"q_t must have shape \(11,\)"):
        ctrl.step(np.zeros(3), action(Q_GRASP), np.zeros(3), np.zeros((3, 2)))
    with pytest.raises(ValueError, match="cop_mm"):
        ctrl.step(Q_GRASP, action(Q_GRASP), np.zeros(3), np.zeros(4))
    out = ctrl.step(Q_GRASP, action(Q_GRASP), np.zeros(3), np.zeros(6))  # flat CoP is accepted
    assert out.cop_error.shape == (3, 2)


def test_bench_reports_ms_per_step():
    res = run_controller_bench(n_steps=30)
    for mode in CONTROLLER_MODES:
        ms = res[f"controller_{mode}_ms_per_step"]
        assert ms > 0  # a timing is reported (lerobot-dextac-bench measures it; tests check behaviour)
        # Bench inputs are mostly reachable; the large default CoP gain can push a few beyond reach.
        assert res[f"controller_{mode}_hold_fraction"] < 0.05


def test_servo_force_limit_comes_from_the_servo_settings(kin):
    """tau_max = torque constant x goal current (0.106 N·m at 300 mA), not the MJCF's actuator range."""
    from lerobot_dextac.servo import ServoSettings

    f, c = in_contact_readings()
    limits = {}
    for ma in (300, 150):
        ctrl = TactileController(
            TactileControllerConfig(mode="force", finger_kp_scale=None),
            kinematics=kin,
            servo=ServoSettings(goal_current_ma=ma),
        )
        limits[ma] = ctrl.step(Q_GRASP, action(Q_GRASP, f_d=(1.0, 1.0, 1.0)), f, c).servo_force_limit_n
    assert np.all(np.isfinite(limits[300])) and np.all(limits[300] > 0)
    np.testing.assert_allclose(limits[150], 0.5 * limits[300], rtol=1e-12)
    assert ServoSettings().torque_limit_nm == pytest.approx(0.106, abs=0.001)
