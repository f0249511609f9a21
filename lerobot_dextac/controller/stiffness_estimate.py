"""The servo stiffness behind eq. (9)'s K, estimated from what the hand measures, not read from a model.

Eq. (9) needs the fingertip stiffness K = 1/(nᵀ J Kq⁻¹ Jᵀ n), with Kq the joint (servo) stiffness. The
MJCF's actuator gain is a model value; the real servos (and the simulated ones, with their gear friction,
damping and torque ceiling) are not exactly that. So K is estimated the way it can be on the real hand:
from a position-controlled push against an object, where each finger stalls and its servos hold the gap
between commanded and measured joints. At a stall the servo torque balances the contact load,

    s · kp_model ⊙ (q_cmd − q_meas)  ≈  Jᵀ n F_t      (per finger, its joints),

with F_t the BioTip's normal force and n its sensor normal, so one least-squares scale s per finger
corrects the model's joint stiffness. Only samples where the finger is loaded (F_t above a floor), at
rest (small joint speed) and below the torque ceiling (a saturated servo says nothing about its gain;
on the real hand, Present_Current below Goal_Current) enter the fit. What the fit cannot see (the
tangential part of the contact force, friction in the gears, the gel's force-gain error) stays in the
estimate, as it would on the real hand.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_dextac.features import FINGERS


@dataclass
class StiffnessSamples:
    """Per control step of a position-controlled push: commanded and measured joints (rad, (T, 11)),
    joint speeds (rad/s, (T, 11)) and the BioTip normal forces (N, (T, 3))."""

    q_cmd: np.ndarray
    q_meas: np.ndarray
    qd_meas: np.ndarray
    force_n: np.ndarray


def fit_kp_scale(kin, samples: StiffnessSamples, torque_limit_nm: float, min_force_n: float = 0.3,
                 max_speed_rad_s: float = 0.05, saturation: float = 0.8) -> tuple[np.ndarray, np.ndarray]:
    """(scale per finger (3,), samples used per finger (3,)) so that ``scale * kp_model`` is the joint
    stiffness the measurements say; NaN where a finger had no usable sample. ``kin``: a
    :class:`~lerobot_dextac.controller.kinematics.HandKinematics`."""
    num, den, used = np.zeros(3), np.zeros(3), np.zeros(3, dtype=int)
    kp = kin.joint_kp_nm_per_rad
    for t in range(len(samples.q_cmd)):
        f = samples.force_n[t]
        if not np.any(np.nan_to_num(f, nan=0.0) > min_force_n):
            continue
        _, rot, jacs = kin.fk_and_jacobians(samples.q_meas[t])
        for i, finger in enumerate(FINGERS):
            idx = kin.finger_joint_idx[finger]
            if not (np.isfinite(f[i]) and f[i] > min_force_n):
                continue
            if np.max(np.abs(samples.qd_meas[t, idx])) > max_speed_rad_s:
                continue
            servo = kp[idx] * (samples.q_cmd[t, idx] - samples.q_meas[t, idx])  # N·m at scale 1
            if np.max(np.abs(servo)) > saturation * torque_limit_nm:
                continue
            # The gel pushes back on the fingertip along -n (n = outward sensor normal).
            load = jacs[i].T @ (rot[i][:, 2] * f[i])  # jacobian columns: this finger's joints
            num[i] += float(load @ servo)
            den[i] += float(servo @ servo)
            used[i] += 1
    with np.errstate(invalid="ignore", divide="ignore"):
        scale = np.where(den > 0, num / den, np.nan)
    return scale, used
