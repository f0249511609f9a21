"""GX11 fingertip kinematics with Pinocchio, built from the simulator's own MJCF file.

One source of truth: the Pinocchio model is parsed from the same ``gx11_hand.xml`` that MuJoCo
simulates (``pin.buildModelFromMJCF``), joints are matched to the GX11 order by name and the BioTip
sensor frames by site name (Pinocchio keeps MJCF sites as ``OP_FRAME`` frames).

Pinocchio 4.1's MJCF parser composes ``euler`` angles as intrinsic rotations even when the file asks
for extrinsic ones (``eulerseq="XYZ"``, upper case, which MuJoCo honours). With the GX11 file that
puts the index and middle fingers in the wrong place (centimetres off). So after parsing, every joint
and frame placement is re-read from MuJoCo's compiled model (which resolves eulerseq, defaults and
quaternions exactly as the simulator does), and FK is checked against MuJoCo at construction; a
mismatch raises instead of silently giving wrong kinematics. Inertias are left as parsed: this
model is for kinematics only.

Frames and units: positions in metres and rotations in the world frame of ``gx11_hand.xml``, which
is the hand base frame (the ``base`` body sits at its origin). A fingertip sensor frame has its
origin at the BioTip dome centre and +z along the outward normal of the gel (the apex is
:data:`DOME_RADIUS_M` along +z); x, y span the tangent plane (see :mod:`lerobot_dextac.tactile.biotip`).
Joint vectors are 11-vectors in GX11 order (joint1..joint11), radians.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np
import pinocchio as pin

from lerobot_dextac.features import FINGER_JOINTS, FINGERS, JOINT_NAMES
from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM

DEFAULT_MJCF_PATH = Path(__file__).resolve().parents[1] / "sim" / "assets" / "gx11_hand.xml"
DOME_RADIUS_M = DOME_RADIUS_MM * 1e-3
# Site name of each finger's BioTip sensor frame.
SENSOR_SITES: dict[str, str] = {f: f"{f}_sensor" for f in FINGERS}
# Tolerance of the construction-time FK check against MuJoCo (metres / rotation-matrix entries).
_SELF_CHECK_TOL = 1e-9


@dataclass
class IKResult:
    """Outcome of one inverse-kinematics solve.

    ``q``: (11,) joint vector, radians, GX11 order, always within the joint limits (only the solved
    fingers' joints differ from the initial guess). ``residual_m``: (3,) final position error norm
    per finger, metres (0 for fingers not solved). ``converged``: (3,) bool, residual below the
    tolerance. ``iterations``: iterations used (shared by the fingers solved together).
    """

    q: np.ndarray
    residual_m: np.ndarray
    converged: np.ndarray
    iterations: int


def _se3_from_mujoco(pos: np.ndarray, xmat: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(xmat, dtype=np.float64).reshape(3, 3).copy(), np.asarray(pos, dtype=np.float64).copy())


def read_joint_kp(mj_model: mujoco.MjModel) -> np.ndarray:
    """Position-actuator stiffness kp per GX11 joint (11,), N·m/rad, read from the MuJoCo model.

    A MuJoCo ``<position>`` actuator produces τ = kp·(ctrl − q) (gainprm[0] = kp, biasprm[1] = −kp);
    that is the joint stiffness the tactile controller's force term relies on (sim-notes).
    """
    kp = np.full(len(JOINT_NAMES), np.nan)
    for a in range(mj_model.nu):
        if mj_model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT:
            continue
        jname = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, int(mj_model.actuator_trnid[a, 0]))
        if jname in JOINT_NAMES:
            # Only the bias term makes it a position servo; use -biasprm[1] (= kp for <position>).
            kp[JOINT_NAMES.index(jname)] = -float(mj_model.actuator_biasprm[a, 1])
    missing = [JOINT_NAMES[i] for i in np.flatnonzero(~np.isfinite(kp) | (kp <= 0))]
    if missing:
        raise ValueError(f"no position actuator with kp > 0 found for joints {missing} in the MJCF model")
    return kp


def read_joint_torque_limit(mj_model: mujoco.MjModel) -> np.ndarray:
    """Largest servo torque per GX11 joint (11,), N·m: min |forcerange| of its actuator (inf if the
    actuator is not force-limited or the joint has none)."""
    limit = np.full(len(JOINT_NAMES), np.inf)
    for a in range(mj_model.nu):
        if mj_model.actuator_trntype[a] != mujoco.mjtTrn.mjTRN_JOINT or not mj_model.actuator_forcelimited[a]:
            continue
        jname = mujoco.mj_id2name(mj_model, mujoco.mjtObj.mjOBJ_JOINT, int(mj_model.actuator_trnid[a, 0]))
        if jname in JOINT_NAMES:
            limit[JOINT_NAMES.index(jname)] = float(np.min(np.abs(mj_model.actuator_forcerange[a])))
    return limit


class HandKinematics:
    """FK, position Jacobians, IK and Cartesian stiffness of the three GX11 fingertip sensor frames.

    Not thread-safe (one Pinocchio ``Data`` is reused for speed); make one instance per thread.
    """

    def __init__(self, mjcf_path: str | Path | None = None):
        self.mjcf_path = Path(mjcf_path) if mjcf_path is not None else DEFAULT_MJCF_PATH
        if not self.mjcf_path.is_file():
            raise FileNotFoundError(f"GX11 MJCF not found: {self.mjcf_path}")
        mj_model = mujoco.MjModel.from_xml_path(str(self.mjcf_path))
        model = pin.buildModelFromMJCF(str(self.mjcf_path))

        # Pinocchio joint order -> GX11 order, by name.
        pin_names = list(model.names)
        missing = [n for n in JOINT_NAMES if n not in pin_names]
        if missing:
            raise ValueError(f"joints {missing} not in the Pinocchio model of {self.mjcf_path}; has {pin_names[1:]}")
        if model.nq != model.nv or any(model.joints[model.getJointId(n)].nq != 1 for n in JOINT_NAMES):
            raise ValueError("expected 1-DoF joints only (GX11 hinges)")
        # gx_to_pin[i] = Pinocchio q index of GX11 joint i.
        self._gx_to_pin = np.array([model.joints[model.getJointId(n)].idx_q for n in JOINT_NAMES])
        if model.nq != len(JOINT_NAMES):
            raise ValueError(f"Pinocchio model has nq={model.nq}, expected {len(JOINT_NAMES)} GX11 joints")
        self._identity_order = bool(np.all(self._gx_to_pin == np.arange(len(JOINT_NAMES))))

        self._mj_joint_ids = np.array([mj_model.joint(n).id for n in JOINT_NAMES])
        self._mj_qadr = mj_model.jnt_qposadr[self._mj_joint_ids]
        if np.any(np.abs(mj_model.qpos0[self._mj_qadr]) > 0):
            # MuJoCo measures hinge angles from `ref`; Pinocchio from the parsed zero. Keep them equal.
            raise ValueError("GX11 joints with a nonzero MJCF `ref` are not supported")
        self.lower = mj_model.jnt_range[self._mj_joint_ids, 0].astype(np.float64).copy()
        self.upper = mj_model.jnt_range[self._mj_joint_ids, 1].astype(np.float64).copy()
        if not np.all(mj_model.jnt_limited[self._mj_joint_ids]):
            raise ValueError("every GX11 joint needs a range in the MJCF")
        self.joint_kp_nm_per_rad = read_joint_kp(mj_model)
        self.joint_torque_limit_nm = read_joint_torque_limit(mj_model)

        self._align_to_mujoco(model, mj_model)
        lo = model.lowerPositionLimit.copy()
        hi = model.upperPositionLimit.copy()
        lo[self._gx_to_pin] = self.lower
        hi[self._gx_to_pin] = self.upper
        model.lowerPositionLimit = lo
        model.upperPositionLimit = hi

        self.model = model
        self.data = model.createData()
        self.frame_ids: dict[str, int] = {}
        for finger, site in SENSOR_SITES.items():
            if not model.existFrame(site):
                raise ValueError(f"sensor site {site!r} not found as a Pinocchio frame in {self.mjcf_path}")
            self.frame_ids[finger] = model.getFrameId(site)
        self._fids = [self.frame_ids[f] for f in FINGERS]
        # Per finger: GX11 indices of its joints and the matching Pinocchio velocity columns.
        self.finger_joint_idx: dict[str, np.ndarray] = {
            f: np.array([JOINT_NAMES.index(j) for j in FINGER_JOINTS[f]]) for f in FINGERS
        }
        self._finger_cols = [self._gx_to_pin[self.finger_joint_idx[f]] for f in FINGERS]
        self._self_check(mj_model)

    # ------------------------------------------------------------------ construction helpers
    def _align_to_mujoco(self, model: pin.Model, mj_model: mujoco.MjModel) -> None:
        """Overwrite joint and frame placements with MuJoCo's compiled ones (see module docstring).

        At q = 0 a Pinocchio joint frame coincides with its MuJoCo body frame moved to the joint anchor,
        so placements are (parent joint pose)⁻¹ · (MuJoCo world pose), all taken at q = 0.
        """
        mj_data = mujoco.MjData(mj_model)
        mj_data.qpos[:] = mj_model.qpos0
        mujoco.mj_kinematics(mj_model, mj_data)
        o_m_joint = [pin.SE3.Identity() for _ in range(model.njoints)]  # world pose of each joint at q=0
        for jid in range(1, model.njoints):
            name = model.names[jid]
            mj_j = mj_model.joint(name).id
            body = mj_model.jnt_bodyid[mj_j]
            o_m_joint[jid] = _se3_from_mujoco(mj_data.xanchor[mj_j], mj_data.xmat[body])
            axis_pin = self._joint_axis(model, jid)
            if axis_pin is None or not np.allclose(axis_pin, mj_model.jnt_axis[mj_j], atol=1e-9):
                raise ValueError(
                    f"joint {name}: Pinocchio axis {axis_pin} differs from MJCF axis {mj_model.jnt_axis[mj_j]}"
                )
        for jid in range(1, model.njoints):
            model.jointPlacements[jid] = o_m_joint[model.parents[jid]].actInv(o_m_joint[jid])
        for frame in model.frames:
            name = frame.name
            if frame.type == pin.FrameType.OP_FRAME:
                sid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_SITE, name)
                if sid < 0:
                    continue
                o_m_f = _se3_from_mujoco(mj_data.site_xpos[sid], mj_data.site_xmat[sid])
            elif frame.type in (pin.FrameType.BODY, pin.FrameType.FIXED_JOINT):
                # The parser names a fixed body's joint "<body>_fixed"; both sit at the body frame.
                bname = name.removesuffix("_fixed") if frame.type == pin.FrameType.FIXED_JOINT else name
                bid = mujoco.mj_name2id(mj_model, mujoco.mjtObj.mjOBJ_BODY, bname)
                if bid < 0:
                    continue
                o_m_f = _se3_from_mujoco(mj_data.xpos[bid], mj_data.xmat[bid])
            else:
                continue
            frame.placement = o_m_joint[frame.parentJoint].actInv(o_m_f)

    @staticmethod
    def _joint_axis(model: pin.Model, jid: int) -> np.ndarray | None:
        """Rotation axis of a 1-DoF revolute joint in its own frame, or None if not revolute."""
        short = model.joints[jid].shortname()
        fixed = {"JointModelRX": (1, 0, 0), "JointModelRY": (0, 1, 0), "JointModelRZ": (0, 0, 1)}
        if short in fixed:
            return np.array(fixed[short], dtype=np.float64)
        if short == "JointModelRevoluteUnaligned":
            return np.asarray(model.joints[jid].extract().axis, dtype=np.float64)
        return None

    def _self_check(self, mj_model: mujoco.MjModel, n: int = 8) -> None:
        """FK of the sensor frames must match MuJoCo at a few fixed pseudo-random configurations."""
        mj_data = mujoco.MjData(mj_model)
        rng = np.random.default_rng(12345)
        site_ids = [mj_model.site(SENSOR_SITES[f]).id for f in FINGERS]
        for _ in range(n):
            q = rng.uniform(self.lower, self.upper)
            mj_data.qpos[:] = mj_model.qpos0
            mj_data.qpos[self._mj_qadr] = q
            mujoco.mj_kinematics(mj_model, mj_data)
            pos, rot = self.fk(q)
            err_p = np.abs(pos - mj_data.site_xpos[site_ids]).max()
            err_r = np.abs(rot - mj_data.site_xmat[site_ids].reshape(-1, 3, 3)).max()
            if err_p > _SELF_CHECK_TOL or err_r > _SELF_CHECK_TOL:
                raise RuntimeError(
                    f"Pinocchio FK disagrees with MuJoCo for {self.mjcf_path} (position error {err_p:.3g} m, "
                    f"rotation error {err_r:.3g}); the MJCF uses a construct this loader does not align"
                )

    # ------------------------------------------------------------------ conversions
    def _to_pin(self, q: np.ndarray) -> np.ndarray:
        q = np.asarray(q, dtype=np.float64)
        if q.shape != (len(JOINT_NAMES),):
            raise ValueError(f"joint vector must have shape ({len(JOINT_NAMES)},), got {q.shape}")
        if self._identity_order:
            return q
        qp = np.empty_like(q)
        qp[self._gx_to_pin] = q
        return qp

    def clip(self, q: np.ndarray) -> np.ndarray:
        """Joint vector (11,) clipped into [lower, upper], radians."""
        return np.clip(q, self.lower, self.upper)

    # ------------------------------------------------------------------ kinematics
    def _update(self, q: np.ndarray, jacobians: bool) -> None:
        qp = self._to_pin(q)
        if jacobians:
            pin.computeJointJacobians(self.model, self.data, qp)  # also runs forward kinematics
            pin.updateFramePlacements(self.model, self.data)
        else:
            pin.framesForwardKinematics(self.model, self.data, qp)

    def fk(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Sensor-frame poses for (thumb, index, middle) at joints ``q`` (11,) rad.

        Returns positions (3, 3) m (row = finger) and rotations (3, 3, 3) (rot[i] columns = the
        sensor's x, y, z axes in the hand base frame; rot[i][:, 2] is the outward gel normal).
        """
        self._update(q, jacobians=False)
        return self._poses()

    def _poses(self) -> tuple[np.ndarray, np.ndarray]:
        pos = np.empty((3, 3))
        rot = np.empty((3, 3, 3))
        for i, fid in enumerate(self._fids):
            m = self.data.oMf[fid]
            pos[i] = m.translation
            rot[i] = m.rotation
        return pos, rot

    def _jac(self, i: int) -> np.ndarray:
        """3 x n_i position Jacobian of finger i (after _update with jacobians), world-aligned axes."""
        j6 = pin.getFrameJacobian(self.model, self.data, self._fids[i], pin.LOCAL_WORLD_ALIGNED)
        return j6[:3, self._finger_cols[i]]

    def fk_and_jacobians(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]]:
        """Positions (3, 3) m, rotations (3, 3, 3) and per-finger position Jacobians at ``q``.

        Jacobian i has shape (3, n_i) (n = 3 thumb, 4 index, 4 middle): d(sensor origin, m, base
        frame) / d(finger joints in FINGER_JOINTS order, rad).
        """
        self._update(q, jacobians=True)
        pos, rot = self._poses()
        return pos, rot, [self._jac(i) for i in range(3)]

    def position_jacobian(self, q: np.ndarray, finger: str) -> np.ndarray:
        """(3, n_finger) position Jacobian of ``finger``'s sensor origin, m/rad, base-frame axes."""
        i = self._finger_index(finger)
        self._update(q, jacobians=True)
        return self._jac(i)

    def gel_apex(self, q: np.ndarray) -> np.ndarray:
        """(3, 3) positions (m) of the three gel apexes: sensor origin + dome radius along +z."""
        pos, rot = self.fk(q)
        return pos + DOME_RADIUS_M * rot[:, :, 2]

    @staticmethod
    def _finger_index(finger: str) -> int:
        if finger not in FINGERS:
            raise ValueError(f"unknown finger {finger!r}; expected one of {FINGERS}")
        return FINGERS.index(finger)

    # ------------------------------------------------------------------ stiffness
    def normal_stiffness(
        self,
        q: np.ndarray,
        finger: str,
        direction: np.ndarray | None = None,
        kp_nm_per_rad: np.ndarray | float | None = None,
    ) -> float:
        """Cartesian stiffness K_n (N/m) of ``finger``'s sensor origin along a unit ``direction``.

        The position servos act as joint springs Kq = diag(kp); mapped to the fingertip they give the
        compliance C = J Kq⁻¹ Jᵀ (m/N), and the stiffness seen along n is K_n = 1 / (nᵀ C n).
        ``direction`` defaults to the sensor +z (outward normal) at ``q``; ``kp_nm_per_rad`` defaults
        to the MJCF actuators' kp (scalar or (11,) in GX11 order).
        """
        i = self._finger_index(finger)
        self._update(q, jacobians=True)
        if direction is None:
            direction = self.data.oMf[self._fids[i]].rotation[:, 2]
        kp = self._kp_vector(kp_nm_per_rad)
        return stiffness_along(self._jac(i), kp[self.finger_joint_idx[finger]], direction)

    def _kp_vector(self, kp: np.ndarray | float | None) -> np.ndarray:
        if kp is None:
            return self.joint_kp_nm_per_rad
        kp = np.broadcast_to(np.asarray(kp, dtype=np.float64), (len(JOINT_NAMES),))
        if not np.all(np.isfinite(kp)) or np.any(kp <= 0):
            raise ValueError(f"joint kp must be finite and > 0 (N·m/rad), got {kp}")
        return kp

    # ------------------------------------------------------------------ inverse kinematics
    def ik(
        self,
        finger: str,
        target_m: np.ndarray,
        q_init: np.ndarray,
        **kwargs,
    ) -> IKResult:
        """Position IK of one finger's sensor origin to ``target_m`` (3,) m, base frame.

        Only that finger's joints move; the others keep ``q_init``. See :meth:`ik_fingers` for the
        solver and its keyword arguments.
        """
        i = self._finger_index(finger)
        targets = np.zeros((3, 3))
        targets[i] = target_m
        mask = np.zeros(3, dtype=bool)
        mask[i] = True
        return self.ik_fingers(targets, q_init, mask, **kwargs)

    def ik_fingers(
        self,
        targets_m: np.ndarray,
        q_init: np.ndarray,
        fingers: np.ndarray | None = None,
        *,
        max_iters: int = 50,
        tol_m: float = 1e-5,
        damping: float = 1e-3,
        max_step_rad: float = 0.3,
    ) -> IKResult:
        """Damped-least-squares position IK of several fingers at once (the chains are independent,
        so one Pinocchio pass per iteration serves all of them).

        targets_m: (3, 3) sensor-origin targets, m, base frame (rows for fingers not solved are ignored).
        q_init: (11,) initial guess, rad (clipped into the limits first).
        fingers: (3,) bool mask of the fingers to solve (default all).
        Each iteration: dq = Jᵀ (J Jᵀ + λ² I)⁻¹ e with λ = ``damping`` (m), step norm capped at
        ``max_step_rad``, then projected onto the joint limits; joints pinned at a limit and pushed
        further out are dropped from J for that step, so the others can still reduce the error.
        Stops per finger when the error is below ``tol_m`` (m), after ``max_iters`` at the latest.
        The result is always within the limits; check ``converged`` / ``residual_m``.
        """
        targets_m = np.asarray(targets_m, dtype=np.float64)
        if targets_m.shape != (3, 3):
            raise ValueError(f"targets_m must have shape (3, 3) (finger x xyz, metres), got {targets_m.shape}")
        active = np.ones(3, dtype=bool) if fingers is None else np.asarray(fingers, dtype=bool).copy()
        if not np.all(np.isfinite(targets_m[active])):
            raise ValueError(f"IK targets must be finite, got {targets_m[active]}")
        q = self.clip(np.asarray(q_init, dtype=np.float64))
        residual = np.zeros(3)
        converged = np.zeros(3, dtype=bool)
        lam2 = damping * damping
        eye = np.eye(3)
        it = 0
        while True:
            self._update(q, jacobians=True)
            todo = []
            for i in np.flatnonzero(active):
                err = targets_m[i] - self.data.oMf[self._fids[i]].translation
                residual[i] = np.linalg.norm(err)
                if residual[i] < tol_m:
                    converged[i] = True
                    active[i] = False
                else:
                    todo.append((i, err))
            if not todo or it >= max_iters:
                break
            it += 1
            for i, err in todo:
                idx = self.finger_joint_idx[FINGERS[i]]
                jac = self._jac(i)
                qi = q[idx]
                dq = _dls_step(jac, err, lam2, eye)
                # Drop joints that sit at a limit and would be pushed past it, then re-solve.
                blocked = ((qi <= self.lower[idx]) & (dq < 0)) | ((qi >= self.upper[idx]) & (dq > 0))
                if blocked.any():
                    jac = jac * (~blocked)
                    dq = _dls_step(jac, err, lam2, eye)
                n = np.linalg.norm(dq)
                if n > max_step_rad:
                    dq *= max_step_rad / n
                q[idx] = np.clip(qi + dq, self.lower[idx], self.upper[idx])
        return IKResult(q=q, residual_m=residual, converged=converged, iterations=it)


def _dls_step(jac: np.ndarray, err: np.ndarray, lam2: float, eye: np.ndarray) -> np.ndarray:
    return jac.T @ np.linalg.solve(jac @ jac.T + lam2 * eye, err)


def servo_force_limit(jac: np.ndarray, torque_limit_nm: np.ndarray, direction: np.ndarray) -> float:
    """Largest force (N) the servos can exert along a unit ``direction`` at a fingertip with (3, n)
    position Jacobian ``jac`` (m/rad) before the first joint reaches its torque limit (n,) N·m:
    τ = Jᵀ n F, so F_max = min_i τ_max,i / |(Jᵀ n)_i|. Beyond it the spring model K(x_d − x) no
    longer holds (the servo saturates)."""
    n = np.asarray(direction, dtype=np.float64)
    n = n / np.linalg.norm(n)
    lever = np.abs(jac.T @ n)  # m: torque per newton at each joint
    with np.errstate(divide="ignore"):
        return float(np.min(np.where(lever > 0, torque_limit_nm / lever, np.inf)))


def stiffness_along(jac: np.ndarray, kp_nm_per_rad: np.ndarray, direction: np.ndarray) -> float:
    """K_n = 1 / (nᵀ J Kq⁻¹ Jᵀ n), N/m, for a (3, n) position Jacobian (m/rad), joint stiffness
    kp (n,) N·m/rad and a direction n (3,) (normalised here). Returns inf where the finger cannot
    move along n at all (J singular along n: the servos then see no load from that direction)."""
    n = np.asarray(direction, dtype=np.float64)
    n = n / np.linalg.norm(n)
    jtn = jac.T @ n  # joint-space image of the direction
    compliance = float(jtn @ (jtn / kp_nm_per_rad))  # m/N
    return float("inf") if compliance <= 0.0 else 1.0 / compliance
