"""DexTac tactile controller (paper section "Dexterous Hand Deployment", eqs. 8-10).

Per step and per finger, from the policy's action (absolute joint targets q_d = q_t + Δq_d, desired
normal force F_d, desired centre of pressure C_d) and the BioTip readings (F_t, C_t):

1. position reference (eq. 8): x_p = f(q_d), the sensor origin at the commanded joints;
2. force-informed reference (eq. 9): x_f = x_p + n·F_d/K, n = the sensor +z at q_d. The sensor +z is
   the OUTWARD gel normal (the gel apex is the dome radius along +z, and the gel faces the object),
   so moving along +z presses deeper into the object. With the position servo seen as a Cartesian
   spring of stiffness K, a target K⁻¹F_d beyond the contact makes the servo push with F_d
   (sim-notes: why replayed joints push too weakly). K is a fixed value or, by default, identified
   each step from the joint stiffness: K = 1/(nᵀ J Kq⁻¹ Jᵀ n), J at q_d. By default n is the sensor +z
   in both force modes, as in the paper, so force and force_cop differ by eq. 10 alone. Optionally
   (``cop_force_direction="contact_normal"``) force_cop pushes, while in contact, along the gel's normal
   at the measured CoP: the CoP says where on the dome the object is touched, so the push goes into the
   contact instead of along the fingertip axis; K is then identified along that same n.
3. CoP-informed reference (eq. 10, only while the finger is in contact): x_r = x_f + R_xy·P·(C_d − C_t),
   CoP in mm converted to m, R_xy = the sensor x, y axes at q_d. Sign: with the object fixed, moving
   the fingertip by d in its tangent plane moves the contact point on the gel by −d, so bringing the
   contact from C_t to C_d needs d = −(C_d − C_t): P = −cop_gain·I (cop_gain > 0). The correction is
   proportional and stateless (eq. 10 is), so it needs a gain well above 1 to hold a finger that is
   being shoved off-centre: the default 3 (with a 15 mm cap) held the thumb on the syringe's domed
   thumb rest in all 80 runs of ``lerobot-dextac-check --seeds=20``; with 0.5 or 1 the thumb still slid
   off in 2 of 4 trial runs (30 mL, 5 mm offset).
4. per-finger damped-least-squares IK from q_d to x_r, then the joint limits.

Safety: every output is finite and within the joint limits. A finger falls back to position control
(its q_d) when its force/CoP reading or its F_d/C_d is missing or not finite, and holds its current
joints when IK cannot reach x_r (residual above ``ik_max_residual_m``); each fallback is reported in
``ControllerStep.fallback`` and logged once when it starts or changes.

Frames and units: positions in metres in the hand base frame (world frame of gx11_hand.xml); forces in
newtons; CoP in mm in the fingertip sensor frame; joints in radians, GX11 order.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field

import numpy as np

from lerobot_dextac.controller.config_tactile_controller import (  # noqa: F401  (re-exported)
    CONTROLLER_MODES,
    FORCE_DIRECTIONS,
    FROM_POLICY,
    TactileControllerConfig,
    resolved,
)
from lerobot_dextac.controller.kinematics import HandKinematics, servo_force_limit
from lerobot_dextac.features import COP_SLICE, FINGERS, FORCE_SLICE, JOINT_SLICE, N_JOINTS, STATE_KEYS
from lerobot_dextac.servo import ServoSettings
from lerobot_dextac.tactile.biotip import cop_is_valid

logger = logging.getLogger(__name__)

ACTION_DIM = len(STATE_KEYS)

@dataclass
class ControllerStep:
    """Everything one controller step computed, for the robot (``q_target``) and for logging.

    Rows of the (3, ...) arrays are fingers in FINGERS order (thumb, index, middle).
    """

    q_target: np.ndarray  # (11,) joint targets, rad, within the limits, always finite
    x_p: np.ndarray  # (3, 3) eq. 8 position reference, m, base frame
    x_f: np.ndarray  # (3, 3) eq. 9 force-informed reference, m
    x_r: np.ndarray  # (3, 3) eq. 10 tactile-informed reference (what IK aimed at), m
    force_error: np.ndarray  # (3,) F_d − F_t, N (NaN where the reading or F_d is missing)
    cop_error: np.ndarray  # (3, 2) C_d − C_t, mm, sensor frame (NaN where missing)
    stiffness_n_per_m: np.ndarray  # (3,) K used along each normal, N/m
    in_contact: np.ndarray  # (3,) bool, measured force above the contact threshold
    ik_residual_m: np.ndarray  # (3,) |f(q_target) − x_r| from IK, m (0 where IK was not needed)
    # (3,) N the servos can push along each normal at q_d before one saturates (MJCF forcerange);
    # F_d above it cannot be reached however deep the target (NaN where not computed).
    servo_force_limit_n: np.ndarray
    finger_modes: tuple[str, ...]  # per finger: "position", "force", "force_cop" or "hold"
    fallback: dict[str, str] = field(default_factory=dict)  # finger -> reason, only fingers that fell back


class TactileController:
    """Turns a DexTac action (20-vector) and tactile readings into GX11 joint targets."""

    def __init__(self, config: TactileControllerConfig | None = None, kinematics: HandKinematics | None = None,
                 servo: ServoSettings | None = None):
        """``servo``: the servos' settings (their torque ceiling bounds the reported servo force limit);
        None = the defaults, what both backends run."""
        config = config if config is not None else TactileControllerConfig()
        config.__post_init__()  # re-validate: fields may have been changed after construction
        self.config = resolved(config)  # from_policy with no checkpoint known here: force_cop
        self.kin = kinematics if kinematics is not None else HandKinematics(self.config.mjcf_path)
        if self.config.joint_kp_nm_per_rad is None:
            self.joint_kp = self.kin.joint_kp_nm_per_rad * self.config.joint_kp_scale
        else:
            self.joint_kp = np.full(N_JOINTS, float(self.config.joint_kp_nm_per_rad) * self.config.joint_kp_scale)
        self._finger_idx = [self.kin.finger_joint_idx[f] for f in FINGERS]
        if self.config.finger_kp_scale is not None:
            for idx, scale in zip(self._finger_idx, self.config.finger_kp_scale, strict=True):
                self.joint_kp[idx] *= float(scale)
        ceiling_nm = (servo if servo is not None else ServoSettings()).torque_limit_nm
        self._torque_limit = [np.full(len(idx), ceiling_nm) for idx in self._finger_idx]
        self._last_reasons: list[str | None] = [None, None, None]
        self._last_q_target: np.ndarray | None = None

    @property
    def mode(self) -> str:
        return self.config.mode

    def reset(self) -> None:
        """Forget the previous command and the logged fallback state (call at episode start)."""
        self._last_reasons = [None, None, None]
        self._last_q_target = None

    # ------------------------------------------------------------------ main step
    def step(
        self,
        q_t: np.ndarray,
        action: np.ndarray,
        force_n: np.ndarray | None,
        cop_mm: np.ndarray | None,
    ) -> ControllerStep:
        """One control step.

        q_t: (11,) measured joints, rad. action: (20,) [q_d (11) rad absolute, F_d (3) N, C_d (6) mm as
        (x, y) per finger]. force_n: (3,) measured normal force F_t, N, or None if unavailable.
        cop_mm: (3, 2) or (6,) measured CoP C_t, mm, sensor frame, or None.
        """
        cfg = self.config
        q_t, q_d, f_d, c_d, f_t, c_t = self._inputs(q_t, action, force_n, cop_mm)
        reasons: list[str | None] = [None, None, None]
        modes = [cfg.mode] * 3
        hold_source = self._hold_pose(q_t)
        q_d = self._joint_targets(q_d, hold_source, reasons, modes)

        # Eq. 8: the position command per fingertip; eqs. 9-10 move it along the normal and the tangent plane.
        x_p, rot, jacs = self.kin.fk_and_jacobians(q_d)
        x_f, x_r = x_p.copy(), x_p.copy()
        stiffness, force_limit = np.full(3, np.nan), np.full(3, np.nan)
        in_contact = np.isfinite(f_t) & (np.nan_to_num(f_t, nan=0.0) > cfg.contact_force_threshold_n)
        for i in range(3):
            if modes[i] in ("position", "hold"):
                continue
            reasons[i] = _fallback_reason(modes[i], f_t[i], f_d[i], c_t[i], c_d[i])
            if reasons[i] is not None:
                modes[i] = "position"
                continue
            x_f[i], x_r[i], stiffness[i], force_limit[i] = self._tactile_reference(
                i, modes[i], bool(in_contact[i]), x_p[i], rot[i], jacs[i], f_d[i], c_d[i], c_t[i])
        needs_ik = np.array([bool(np.any(x_r[i] != x_p[i])) for i in range(3)])

        q_target, residual = self._solve_ik(x_r, q_d, needs_ik, hold_source, reasons, modes)
        self._last_q_target = q_target.copy()
        self._log_reasons(reasons)

        with np.errstate(invalid="ignore"):
            force_error = f_d - f_t
            cop_error = c_d - c_t
        return ControllerStep(
            q_target=q_target,
            x_p=x_p,
            x_f=x_f,
            x_r=x_r,
            force_error=force_error,
            cop_error=cop_error,
            stiffness_n_per_m=stiffness,
            in_contact=in_contact,
            ik_residual_m=residual,
            servo_force_limit_n=force_limit,
            finger_modes=tuple(modes),
            fallback={FINGERS[i]: r for i, r in enumerate(reasons) if r is not None},
        )

    # ------------------------------------------------------------------ the step's parts
    @staticmethod
    def _inputs(q_t, action, force_n, cop_mm):
        """(q_t, q_d, F_d, C_d (3, 2), F_t, C_t (3, 2)) as float arrays; a missing reading is NaN."""
        q_t = _as_vector(q_t, (N_JOINTS,), "q_t")
        action = _as_vector(action, (ACTION_DIM,), "action")
        f_t = np.full(3, np.nan) if force_n is None else _as_vector(force_n, (3,), "force_n")
        c_t = np.full((3, 2), np.nan) if cop_mm is None else _as_vector(cop_mm, None, "cop_mm").reshape(-1)
        if c_t.size != 6:
            raise ValueError(f"cop_mm must have shape (3, 2) or (6,), got {np.shape(cop_mm)}")
        q_d, f_d, c_d = action[JOINT_SLICE].copy(), action[FORCE_SLICE], action[COP_SLICE].reshape(3, 2)
        return q_t, q_d, f_d, c_d, f_t, c_t.reshape(3, 2)

    def _joint_targets(self, q_d, hold_source, reasons, modes) -> np.ndarray:
        """The policy's joint targets within the joint limits; a finger without a finite target holds."""
        for i, idx in enumerate(self._finger_idx):
            if not np.all(np.isfinite(q_d[idx])):
                reasons[i] = f"q_d not finite: {q_d[idx].tolist()}, holding current joints"
                q_d[idx] = hold_source[idx]
                modes[i] = "hold"
        return self.kin.clip(q_d)

    def _tactile_reference(self, i, mode, in_contact, x_p, rot, jac, f_d, c_d, c_t):
        """(x_f, x_r, K, servo force limit) of finger ``i``: eq. 9 along the push direction, then eq. 10."""
        cfg = self.config
        # Eq. 9: along the outward normal (+z presses into the object).
        direction = rot[:, 2]
        if mode == "force_cop" and in_contact and cfg.cop_force_direction == "contact_normal":
            direction = rot @ _dome_normal(c_t)
        k = self._stiffness(jac, i, direction)
        limit = servo_force_limit(jac, self._torque_limit[i], direction)
        depth = min(np.clip(f_d, 0.0, cfg.max_force_n) / k, cfg.max_normal_correction_m)
        x_f = x_p + depth * direction
        x_r = x_f
        # Eq. 10, only in contact and towards a C_d taught in contact: a CoP away from contact means
        # nothing (the gel reads the defined no-contact CoP), and a C_d that comes with an F_d below the
        # CoP floor was never a contact location (the policy's CoP loss skips such frames).
        if mode == "force_cop" and in_contact and cop_is_valid(f_d):
            shift = (-cfg.cop_gain * 1e-3) * (c_d - c_t)  # sensor-frame (x, y), m
            n = np.hypot(shift[0], shift[1])
            if n > cfg.max_tangential_correction_m:
                shift *= cfg.max_tangential_correction_m / n
            x_r = x_f + rot[:, 0] * shift[0] + rot[:, 1] * shift[1]
        return x_f, x_r, k, limit

    def _solve_ik(self, x_r, q_d, needs_ik, hold_source, reasons, modes) -> tuple[np.ndarray, np.ndarray]:
        """(joint targets, IK residual per finger, m): damped least squares towards x_r for the fingers that
        moved; a finger whose x_r is out of reach holds rather than chase a wrong pose."""
        cfg = self.config
        q_target, residual = q_d.copy(), np.zeros(3)
        if needs_ik.any():
            res = self.kin.ik_fingers(x_r, q_d, needs_ik, max_iters=cfg.ik_max_iters, tol_m=cfg.ik_tol_m,
                                      damping=cfg.ik_damping_m)
            residual = res.residual_m
            for i in np.flatnonzero(needs_ik):
                idx = self._finger_idx[i]
                if residual[i] > cfg.ik_max_residual_m:
                    q_target[idx] = hold_source[idx]
                    reasons[i] = (f"x_r out of reach: IK residual {residual[i] * 1e3:.2f} mm > "
                                  f"{cfg.ik_max_residual_m * 1e3:.2f} mm, holding current joints")
                    modes[i] = "hold"
                else:
                    q_target[idx] = res.q[idx]
        return self.kin.clip(q_target), residual

    # ------------------------------------------------------------------ helpers
    def _stiffness(self, jac: np.ndarray, i: int, normal: np.ndarray) -> float:
        if self.config.stiffness_n_per_m is not None:
            return float(self.config.stiffness_n_per_m)
        jtn = jac.T @ normal
        compliance = float(jtn @ (jtn / self.joint_kp[self._finger_idx[i]]))  # m/N
        # Singular along n (finger stretched along its normal): the servos carry no normal load, so
        # no extra depth is needed; inf gives depth 0.
        return float("inf") if compliance <= 0.0 else 1.0 / compliance

    def _hold_pose(self, q_t: np.ndarray) -> np.ndarray:
        """Where a finger goes when it must hold: its measured joints, or (per joint, where the
        measurement is not finite) the previous command, or the limit-clipped zero pose."""
        fallback = self._last_q_target if self._last_q_target is not None else self.kin.clip(np.zeros(N_JOINTS))
        return self.kin.clip(np.where(np.isfinite(q_t), q_t, fallback))

    def _log_reasons(self, reasons: list[str | None]) -> None:
        # Log transitions only (by the reason's kind, the text before ":"): a dead sensor at 30 Hz
        # must not flood the log.
        for i, r in enumerate(reasons):
            kind = None if r is None else r.split(":")[0]
            last = self._last_reasons[i]
            if kind != last:
                if r is not None:
                    logger.warning("tactile controller, %s: %s", FINGERS[i], r)
                else:
                    logger.info("tactile controller, %s: back to %s mode", FINGERS[i], self.config.mode)
            self._last_reasons[i] = kind


def _fallback_reason(mode: str, f_t: float, f_d: float, c_t: np.ndarray, c_d: np.ndarray) -> str | None:
    """Why a finger in a force mode falls back to position control this step (None: it does not)."""
    if not np.isfinite(f_t):
        return f"force reading not finite: {f_t!r} N, position mode"
    if not np.isfinite(f_d):
        return f"F_d not finite: {f_d!r}, position mode"
    if mode == "force_cop" and not np.all(np.isfinite(c_t)):
        return f"CoP reading not finite: {c_t.tolist()} mm, position mode"
    if mode == "force_cop" and not np.all(np.isfinite(c_d)):
        return f"C_d not finite: {c_d.tolist()}, position mode"
    return None


def _dome_normal(cop_mm: np.ndarray) -> np.ndarray:
    """Outward gel normal (sensor frame) at the dome point above the CoP (x, y in mm)."""
    from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM

    x, y = float(cop_mm[0]), float(cop_mm[1])
    z = np.sqrt(max(DOME_RADIUS_MM**2 - x * x - y * y, 0.0))
    n = np.array([x, y, z])
    return n / np.linalg.norm(n)


def _as_vector(x, shape: tuple[int, ...] | None, name: str) -> np.ndarray:
    try:
        arr = np.asarray(x, dtype=np.float64)
    except (TypeError, ValueError) as err:
        raise ValueError(f"{name} must be numeric, got {x!r}") from err
    if shape is not None and arr.shape != shape:
        raise ValueError(f"{name} must have shape {shape}, got {arr.shape}")
    return arr
