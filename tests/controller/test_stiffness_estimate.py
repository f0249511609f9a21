"""Estimating the servo stiffness behind eq. (9)'s K from stalled pushes."""

import numpy as np
import pytest

from lerobot_dextac.controller.kinematics import HandKinematics
from lerobot_dextac.controller.stiffness_estimate import StiffnessSamples, fit_kp_scale
from lerobot_dextac.features import FINGERS

TORQUE_LIMIT_NM = 0.106


@pytest.fixture(scope="module")
def kin():
    return HandKinematics()


def _stalled_samples(kin, true_scale, n=40, seed=0, saturate_every=0):
    """Stalls where the servo torque (true_scale x model kp x gap) balances the BioTip's normal force."""
    rng = np.random.default_rng(seed)
    lo, hi = kin.lower, kin.upper
    rows = {"q_cmd": [], "q_meas": [], "qd_meas": [], "force_n": []}
    for t in range(n):
        q = lo + (hi - lo) * rng.uniform(0.3, 0.7, len(lo))
        force = rng.uniform(0.5, 2.0, 3)
        _, rot, jacs = kin.fk_and_jacobians(q)
        q_cmd = q.copy()
        for i, f in enumerate(FINGERS):
            idx = kin.finger_joint_idx[f]
            tau = jacs[i].T @ (rot[i][:, 2] * force[i])
            q_cmd[idx] = q[idx] + tau / (true_scale[i] * kin.joint_kp_nm_per_rad[idx])
            if saturate_every and t % saturate_every == 0:
                q_cmd[idx] += 1.0  # a saturated servo: the gap says nothing about the gain
        rows["q_cmd"].append(q_cmd)
        rows["q_meas"].append(q)
        rows["qd_meas"].append(np.zeros_like(q))
        rows["force_n"].append(force)
    return StiffnessSamples(**{k: np.asarray(v) for k, v in rows.items()})


def test_fit_recovers_the_servo_stiffness_of_stalled_fingers(kin):
    true = np.array([0.7, 1.2, 0.9])
    # A large torque limit: the synthetic torques are not capped.
    scale, used = fit_kp_scale(kin, _stalled_samples(kin, true), torque_limit_nm=100.0)
    np.testing.assert_allclose(scale, true, rtol=1e-9)
    assert np.all(used == 40)


def test_fit_skips_saturated_moving_and_unloaded_samples(kin):
    true = np.array([0.8, 0.8, 0.8])
    samples = _stalled_samples(kin, true, saturate_every=3)
    samples.qd_meas[1] = 1.0  # moving: not a stall
    samples.force_n[2] = 0.0  # no load
    scale, used = fit_kp_scale(kin, samples, torque_limit_nm=1.0)  # saturated: gap torque 1 N·m > 0.8
    np.testing.assert_allclose(scale, true, rtol=1e-9)
    assert np.all(used == 40 - 14 - 2)  # 14 saturated (t % 3 == 0), 1 moving, 1 unloaded
    empty = StiffnessSamples(samples.q_cmd[:1], samples.q_meas[:1], samples.qd_meas[:1], np.zeros((1, 3)))
    assert np.all(np.isnan(fit_kp_scale(kin, empty, torque_limit_nm=1.0)[0]))


@pytest.mark.slow
def test_estimate_cli_on_the_simulated_hand(tmp_path, capsys):
    """One position-controlled push per finger: finite scales from real MuJoCo stalls, and the CLI's median."""
    import json

    from lerobot_dextac.scripts import estimate_stiffness

    out = tmp_path / "k.json"
    assert estimate_stiffness.main(["--sizes=[30]", "--seeds=1", "--first_seed=1", "--workers=1", f"--json={out}"]) == 0
    body = json.loads(out.read_text())
    # docs/physics.md publishes the single runs' range, 0.52-1.37 (seed 1 at 30 mL: 1.113 / 0.605 / 0.567);
    # 5 % margin either side.
    assert body["seeds"] == [1] and all(s is not None and 0.49 < s < 1.44 for s in body["runs"][0]["scale"])
    # Seed 1's index finger stalls 29 control steps (1 s) on the current physics, the others 300+; a scalar
    # least-squares fit needs far fewer.
    assert all(n >= 20 for n in body["runs"][0]["samples"])
    assert "median joint-stiffness scale" in capsys.readouterr().out
