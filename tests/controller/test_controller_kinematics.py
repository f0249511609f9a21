"""Pinocchio fingertip kinematics against the MuJoCo model it is built from."""

from __future__ import annotations

import mujoco
import numpy as np
import pytest

from lerobot_dextac.controller.kinematics import DOME_RADIUS_M, SENSOR_SITES, HandKinematics, stiffness_along
from lerobot_dextac.features import FINGER_JOINTS, FINGERS, JOINT_NAMES


@pytest.fixture(scope="module")
def kin() -> HandKinematics:
    return HandKinematics()


@pytest.fixture(scope="module")
def mj(kin):
    model = mujoco.MjModel.from_xml_path(str(kin.mjcf_path))
    return model, mujoco.MjData(model)


def _mj_set(mj, q):
    model, data = mj
    for name, v in zip(JOINT_NAMES, q, strict=True):
        data.qpos[model.jnt_qposadr[model.joint(name).id]] = v
    mujoco.mj_kinematics(model, data)
    mujoco.mj_comPos(model, data)


def _random_q(kin, rng, n):
    return rng.uniform(kin.lower, kin.upper, size=(n, len(JOINT_NAMES)))


def test_joint_limits_match_mjcf(kin, mj):
    model, _ = mj
    for i, name in enumerate(JOINT_NAMES):
        lo, hi = model.jnt_range[model.joint(name).id]
        assert kin.lower[i] == lo and kin.upper[i] == hi, name
    assert np.all(kin.joint_kp_nm_per_rad > 0)


def test_fk_matches_mujoco_sites(kin, mj):
    model, data = mj
    rng = np.random.default_rng(0)
    worst_p = worst_r = 0.0
    for q in _random_q(kin, rng, 300):
        _mj_set(mj, q)
        pos, rot = kin.fk(q)
        for i, f in enumerate(FINGERS):
            sid = model.site(SENSOR_SITES[f]).id
            worst_p = max(worst_p, np.abs(pos[i] - data.site_xpos[sid]).max())
            worst_r = max(worst_r, np.abs(rot[i] - data.site_xmat[sid].reshape(3, 3)).max())
    assert worst_p < 1e-6  # metres: far below the sub-millimetre requirement
    assert worst_r < 1e-6


def test_jacobian_matches_mujoco(kin, mj):
    model, data = mj
    rng = np.random.default_rng(1)
    jacp = np.zeros((3, model.nv))
    for q in _random_q(kin, rng, 30):
        _mj_set(mj, q)
        _, _, jacs = kin.fk_and_jacobians(q)
        for i, f in enumerate(FINGERS):
            mujoco.mj_jacSite(model, data, jacp, None, model.site(SENSOR_SITES[f]).id)
            cols = [model.jnt_dofadr[model.joint(j).id] for j in FINGER_JOINTS[f]]
            np.testing.assert_allclose(jacs[i], jacp[:, cols], atol=1e-9)
            np.testing.assert_allclose(kin.position_jacobian(q, f), jacs[i], atol=1e-12)


def test_sensor_z_is_outward_normal(kin, mj):
    """The apex (site + 10 mm z) is the distal point of the pad, and the fingertip's mass sits on
    the other side (-z): so +z points out of the finger, into whatever the gel touches."""
    model, data = mj
    rng = np.random.default_rng(2)
    for q in _random_q(kin, rng, 20):
        _mj_set(mj, q)
        pos, rot = kin.fk(q)
        apex = kin.gel_apex(q)
        for i, f in enumerate(FINGERS):
            pad = model.geom(f"{f}_pad").id
            np.testing.assert_allclose(data.geom_xpos[pad], pos[i], atol=1e-9)  # dome centre
            assert np.linalg.norm(apex[i] - pos[i]) == pytest.approx(model.geom_size[pad, 0], abs=1e-9)
            assert DOME_RADIUS_M == pytest.approx(model.geom_size[pad, 0])
            tip = model.body(f"{f}_tip").id
            assert np.dot(data.xipos[tip] - pos[i], rot[i][:, 2]) < 0  # finger body behind the gel
            parent = model.body_parentid[tip]  # distal link: the apex is farther out than the centre
            assert np.linalg.norm(apex[i] - data.xpos[parent]) > np.linalg.norm(pos[i] - data.xpos[parent])


@pytest.mark.parametrize("finger", FINGERS)
def test_ik_round_trip(kin, finger):
    rng = np.random.default_rng(3 + FINGERS.index(finger))
    idx = kin.finger_joint_idx[finger]
    worst = 0.0
    for q in _random_q(kin, rng, 40):
        target = kin.fk(q)[0][FINGERS.index(finger)]
        q0 = q.copy()
        q0[idx] = kin.clip(q + rng.uniform(-0.15, 0.15, q.shape))[idx]
        res = kin.ik(finger, target, q0, max_iters=100)
        assert np.all(res.q >= kin.lower) and np.all(res.q <= kin.upper)
        other = np.setdiff1d(np.arange(len(JOINT_NAMES)), idx)
        np.testing.assert_array_equal(res.q[other], q0[other])  # other fingers untouched
        err = np.linalg.norm(kin.fk(res.q)[0][FINGERS.index(finger)] - target)
        assert err == pytest.approx(res.residual_m[FINGERS.index(finger)], abs=1e-12)
        worst = max(worst, err)
        assert res.converged[FINGERS.index(finger)], (q, err)
    assert worst < 1e-4  # 0.1 mm


def test_ik_all_fingers_at_once(kin):
    rng = np.random.default_rng(7)
    q = _random_q(kin, rng, 1)[0]
    targets = kin.fk(q)[0]
    res = kin.ik_fingers(targets, kin.clip(q + 0.1), max_iters=100)
    assert res.converged.all()
    assert np.abs(kin.fk(res.q)[0] - targets).max() < 1e-4


def test_ik_unreachable_reports_and_respects_limits(kin):
    q = 0.5 * (kin.lower + kin.upper)
    target = kin.fk(q)[0][1] + np.array([0.0, 0.3, 0.0])  # 30 cm beyond the index finger's reach
    res = kin.ik("index", target, q, max_iters=40)
    assert not res.converged[1]
    assert res.residual_m[1] > 0.1
    assert res.iterations == 40
    assert np.all(res.q >= kin.lower) and np.all(res.q <= kin.upper)


def test_ik_bad_inputs(kin):
    q = np.zeros(len(JOINT_NAMES))
    with pytest.raises(ValueError, match="unknown finger 'ring'"):
        kin.ik("ring", np.zeros(3), q)
    with pytest.raises(ValueError, match="finite"):
        kin.ik("thumb", np.array([np.nan, 0, 0]), q)
    with pytest.raises(ValueError, match=r"shape \(11,\)"):
        kin.fk(np.zeros(10))


def test_stiffness_formula_and_scaling(kin):
    q = 0.5 * (kin.lower + kin.upper)
    for f in FINGERS:
        jac = kin.position_jacobian(q, f)
        n = kin.fk(q)[1][FINGERS.index(f)][:, 2]
        kp = kin.joint_kp_nm_per_rad[kin.finger_joint_idx[f]]
        expected = 1.0 / (n @ jac @ np.diag(1.0 / kp) @ jac.T @ n)
        assert kin.normal_stiffness(q, f) == pytest.approx(expected, rel=1e-12)
        # Twice the servo gain, twice the fingertip stiffness.
        assert kin.normal_stiffness(q, f, kp_nm_per_rad=2 * kin.joint_kp_nm_per_rad) == pytest.approx(2 * expected)
    assert stiffness_along(np.zeros((3, 3)), np.ones(3), np.array([0, 0, 1.0])) == float("inf")


def _free_hand(kin, timestep: float | None = None):
    """The hand alone in MuJoCo with no gravity, joint friction or contacts (Coulomb friction would
    hide part of a small deflection), and the test pose q0."""
    model = mujoco.MjModel.from_xml_path(str(kin.mjcf_path))
    model.opt.gravity[:] = 0.0
    model.dof_frictionloss[:] = 0.0
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    if timestep is not None:
        model.opt.timestep = timestep
    q0 = kin.clip(np.array([0.8, 0.6, 0.6, 0.5, 0.1, 0.7, 0.6, 0.5, -0.1, 0.7, 0.6]))
    return model, mujoco.MjData(model), q0


def _push_sensor_origin(model, data, q0, finger: str, force_n: np.ndarray, steps: int) -> np.ndarray:
    """Servos held at q0; ``force_n`` (world frame, N) applied at the finger's sensor origin for
    ``steps`` physics steps. Returns the sensor origin's final position (m)."""
    mujoco.mj_resetData(model, data)
    data.qpos[:] = q0
    data.ctrl[:] = q0
    body, site = model.body(f"{finger}_tip").id, model.site(SENSOR_SITES[finger]).id
    for _ in range(steps):
        mujoco.mj_kinematics(model, data)
        data.qfrc_applied[:] = 0.0
        point = data.site_xpos[site].copy()
        mujoco.mj_applyFT(model, data, force_n, np.zeros(3), point, body, data.qfrc_applied)
        mujoco.mj_step(model, data)
    mujoco.mj_kinematics(model, data)
    return data.site_xpos[site].copy()


def test_stiffness_matches_mujoco_servo(kin):
    """Physical check of K = 1/(nᵀ J Kq⁻¹ Jᵀ n): hold the servos at q0 in MuJoCo, push the sensor
    origin with a small force along its normal, and compare the settled deflection with F/K."""
    model, data, q0 = _free_hand(kin, timestep=0.001)
    force = 0.2  # N, small: linear regime
    pos0, rot0 = kin.fk(q0)
    for i, f in enumerate(FINGERS):
        n = rot0[i][:, 2]
        k = kin.normal_stiffness(q0, f)
        deflection = np.dot(_push_sensor_origin(model, data, q0, f, force * n, steps=1500) - pos0[i], n)
        assert deflection == pytest.approx(force / k, rel=0.05), (f, deflection, force / k)


def test_servo_force_limit_matches_mujoco_saturation(kin):
    """At 0.1·servo_force_limit along the normal the most loaded servo settles at 10 % of its torque
    limit (τ = Jᵀ n F); at 2.5· it saturates at the limit. (With kp = 1 N·m/rad a servo reaches
    0.4 N·m only 0.4 rad off target, so near the limit the finger has moved far from q0 and the
    limit computed at q0 is only indicative; hence the check at 10 %.)"""
    from lerobot_dextac.controller.kinematics import servo_force_limit

    model, data, q0 = _free_hand(kin)
    f = "index"
    i = FINGERS.index(f)
    n = kin.fk(q0)[1][i][:, 2]
    idx = kin.finger_joint_idx[f]
    limit = kin.joint_torque_limit_nm[idx]
    f_max = servo_force_limit(kin.position_jacobian(q0, f), limit, n)
    assert 0 < f_max < np.inf
    act = [model.actuator(j).id for j in FINGER_JOINTS[f]]
    ratios = []
    for force in (0.1 * f_max, 2.5 * f_max):
        _push_sensor_origin(model, data, q0, f, force * n, steps=400)
        ratios.append(np.max(np.abs(data.actuator_force[act]) / limit))
    assert ratios[0] == pytest.approx(0.1, abs=0.015)  # the deflection changes J slightly
    assert ratios[1] == pytest.approx(1.0, abs=1e-9)
