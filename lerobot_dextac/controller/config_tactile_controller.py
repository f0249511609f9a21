"""Settings of the DexTac tactile controller, kept apart from the controller so configs (robot, env)
can embed them without importing Pinocchio or MuJoCo. Units are in the names; see
:mod:`lerobot_dextac.controller.tactile_controller` for the equations.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

CONTROLLER_MODES: tuple[str, ...] = ("position", "force", "force_cop")
# Not a mode the controller runs: the mode the deployed checkpoint was made for (a dextac_act's
# use_force_correction / use_cop_correction; the robot's and the env's configs look it up when they are built),
# or DEFAULT_MODE where no checkpoint names one.
FROM_POLICY = "from_policy"
DEFAULT_MODE = "force_cop"  # the paper's DexTac
FORCE_DIRECTIONS: tuple[str, ...] = ("sensor_z", "contact_normal")
# Joint-stiffness scale per finger (thumb, index, middle) against the MJCF's servo gain, estimated from
# position-controlled pushes (median of 40 runs: `lerobot-dextac-estimate-stiffness --seeds=10`, all
# sizes, tuning seeds 0-9, on the physics with the validated contact settings and the sourced flanges and
# presses, which put the index and middle contacts on the flange's edge). The fit sees only the BioTip's
# normal force, so it is off the simulated servos' true 1.0 (thumb above, index and middle below): the
# controller works with an estimated K, as on the real hand.
ESTIMATED_FINGER_KP_SCALE: tuple[float, float, float] = (1.177, 0.608, 0.599)


@dataclass
class TactileControllerConfig:
    """Tactile controller settings (plain fields, draccus-friendly)."""

    # "position": replay q_d (no tactile terms); "force": eq. 9; "force_cop": eqs. 9 and 10 (the paper's);
    # "from_policy": the deployed checkpoint's mode (a w/o Tactile dextac_act: position), else force_cop.
    mode: str = FROM_POLICY
    # Direction of the eq. 9 offset in force_cop mode: "sensor_z" (the fingertip's normal, as in the
    # paper, and as force mode always pushes, so force and force_cop differ only by eq. 10) or
    # "contact_normal" (the gel's normal at the measured CoP, an option reported as its own row).
    cop_force_direction: str = "sensor_z"
    # Hand model; None = the packaged lerobot_dextac/sim/assets/gx11_hand.xml.
    mjcf_path: str | None = None
    # Fingertip stiffness K along the sensor normal, N/m. None = identify each step from the joint
    # stiffness below via the Jacobian (K = 1/(nᵀ J Kq⁻¹ Jᵀ n)).
    stiffness_n_per_m: float | None = None
    # Joint (servo) stiffness kp, N·m/rad, same for every joint. None = read from the MJCF actuators.
    joint_kp_nm_per_rad: float | None = None
    # Per finger (thumb, index, middle), the estimated joint stiffness against the one above (see
    # lerobot_dextac.controller.stiffness_estimate); None = the model's gain as it is (exact in the sim).
    finger_kp_scale: tuple[float, float, float] | None = ESTIMATED_FINGER_KP_SCALE
    # One more factor on top, for sensitivity runs (lerobot-dextac-check --sweep=controller_k_scale=...).
    joint_kp_scale: float = 1.0
    # CoP gain g: P = −g·I in the sensor x, y axes; metres of fingertip motion per metre of CoP error.
    cop_gain: float = 3.0
    # A finger is in contact (CoP term active) when its measured force exceeds this, N.
    contact_force_threshold_n: float = 0.2
    # F_d is clipped to [0, max_force_n], N, before use.
    max_force_n: float = 10.0
    # Per-step clamps of the corrections added to x_p: along the normal (force term) and in the
    # tangent plane (CoP term), metres.
    max_normal_correction_m: float = 0.03
    max_tangential_correction_m: float = 0.015
    # IK: iterations, convergence tolerance (m), DLS damping λ (m), and the residual (m) above which
    # the target counts as unreachable and the finger holds its current joints.
    ik_max_iters: int = 30
    ik_tol_m: float = 1e-5
    ik_damping_m: float = 2e-3
    ik_max_residual_m: float = 5e-3

    def __post_init__(self) -> None:
        if self.mode not in (*CONTROLLER_MODES, FROM_POLICY):
            raise ValueError(
                f"unknown tactile controller mode {self.mode!r}; allowed: {', '.join((*CONTROLLER_MODES, FROM_POLICY))}"
            )
        if self.cop_force_direction not in FORCE_DIRECTIONS:
            raise ValueError(
                f"unknown cop_force_direction {self.cop_force_direction!r}; allowed: {', '.join(FORCE_DIRECTIONS)}"
            )
        positive = {
            "max_force_n": self.max_force_n,
            "joint_kp_scale": self.joint_kp_scale,
            "ik_tol_m": self.ik_tol_m,
            "ik_max_residual_m": self.ik_max_residual_m,
        }
        if self.stiffness_n_per_m is not None:
            positive["stiffness_n_per_m"] = self.stiffness_n_per_m
        if self.joint_kp_nm_per_rad is not None:
            positive["joint_kp_nm_per_rad"] = self.joint_kp_nm_per_rad
        if self.finger_kp_scale is not None:
            if len(self.finger_kp_scale) != 3:
                raise ValueError(f"finger_kp_scale needs 3 values (thumb, index, middle), got {self.finger_kp_scale!r}")
            positive.update({f"finger_kp_scale[{i}]": v for i, v in enumerate(self.finger_kp_scale)})
        non_negative = {
            "cop_gain": self.cop_gain,
            "contact_force_threshold_n": self.contact_force_threshold_n,
            "max_normal_correction_m": self.max_normal_correction_m,
            "max_tangential_correction_m": self.max_tangential_correction_m,
            "ik_damping_m": self.ik_damping_m,
        }
        for name, v in positive.items():
            if not (np.isfinite(v) and v > 0):
                raise ValueError(f"{name} must be finite and > 0, got {v!r}")
        for name, v in non_negative.items():
            if not (np.isfinite(v) and v >= 0):
                raise ValueError(f"{name} must be finite and >= 0, got {v!r}")
        if self.ik_max_iters < 1:
            raise ValueError(f"ik_max_iters must be >= 1, got {self.ik_max_iters!r}")


def resolved(controller: TactileControllerConfig, policy_mode: str | None = None) -> TactileControllerConfig:
    """``controller`` with a mode the controller runs: ``from_policy`` becomes ``policy_mode`` (the checkpoint's),
    else DEFAULT_MODE; any other mode stays."""
    if controller.mode != FROM_POLICY:
        return controller
    return replace(controller, mode=policy_mode if policy_mode is not None else DEFAULT_MODE)


def as_controller_config(controller: TactileControllerConfig | str | None) -> TactileControllerConfig:
    """``controller`` as a config: a config as it is, a mode name with the other settings at their defaults, or
    None for the default (``from_policy``). The config checks the mode and names the allowed ones."""
    if controller is None or isinstance(controller, str):
        return TactileControllerConfig(**({} if controller is None else {"mode": controller}))
    if not isinstance(controller, TactileControllerConfig):
        raise TypeError(f"controller must be a TactileControllerConfig or a mode name, got {controller!r}")
    return controller
