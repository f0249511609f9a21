"""The simulated DexTac world: GX11 hand, three BioTip gels, the syringe, the fixed camera.

One :meth:`DextacSim.step` is one 30 Hz control step (16 physics substeps of 1/480 s). In teaching mode
the position servos are off (torque off: zero gain, the joints keep only their gear friction and
damping) and the fingers move only under applied forces, as the real GX11 does when a person guides
it; in deployment mode the servos track joint targets with XL330-like gains and torque limits.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import mujoco
import numpy as np

from lerobot_dextac.features import FINGERS, JOINT_NAMES
from lerobot_dextac.hand_state import FingertipFrame, HandState
from lerobot_dextac.servo import ServoSettings
from lerobot_dextac.sim.marker_tracking import MarkerTracker, MarkerTrackingSettings
from lerobot_dextac.sim.outcome import OutcomeMonitor
from lerobot_dextac.sim.scene import THUMB_REST_FRICTION, build_model
from lerobot_dextac.sim.syringe import (
    AXIS_TILT_RAD,
    SyringePose,
    SyringePoseOffset,
    SyringePoseRange,
    sample_pose,
    syringe_spec,
)
from lerobot_dextac.tactile.biotip import read_markers
from lerobot_dextac.tactile.gel_model import GelModel, PadContact
from lerobot_dextac.task_settings import START_MODES, check_choice, check_friction, check_image_hw

CONTROL_HZ = 30
SUBSTEPS = 16
_BAD_STATE_WARNINGS = (
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
    mujoco.mjtWarning.mjWARN_BADQACC,
)
MODES = ("teaching", "deployment")
# Joint angles of the open hand at the start of Experiment A (fingers extended away from the syringe).
OPEN_HAND_Q = np.array([1.2, -0.1, 0.2, -0.2, 0.0, 0.3, 0.5, -0.2, 0.0, 0.3, 0.5])


@dataclass
class SimConfig:
    syringe_ml: int = 30
    seed: int = 0
    start: str = "open"  # "open" (Experiment A) or "grasped" (Experiment B)
    mode: str = "deployment"  # "teaching" or "deployment"
    fixed_camera_hw: tuple[int, int] = (96, 128)
    tactile_hw: tuple[int, int] = (96, 128)
    render_images: bool = True
    extra_syringe_offset_m: tuple[float, float, float] | None = None
    max_episode_s: float = 15.0
    # Physics the sensitivity sweeps vary (lerobot-dextac-check --sweep); defaults are the scene's.
    thumb_rest_friction: float = THUMB_REST_FRICTION  # silicone gel on the polypropylene thumb rest
    axis_tilt_deg: float = float(np.degrees(AXIS_TILT_RAD))  # syringe axis below the fingers' direction
    servo_kp_scale: float = 1.0  # servo stiffness (position gain) against the hand model's
    # The scripted teacher varies per seed like a person (grasp point, speed, push); False: nominal.
    teacher_variation: bool = True
    # Where each seed's syringe sits: half-widths of the uniform pose randomization (sim.syringe).
    pose_range: SyringePoseRange = field(default_factory=SyringePoseRange)
    # A fixed shift of every seed's pose (robustness points; not physics, each record states it).
    pose_offset: SyringePoseOffset = field(default_factory=SyringePoseOffset)
    # The XL330 settings the real hand runs (current-based position): torque ceiling = Kt x goal current.
    servo: ServoSettings = field(default_factory=ServoSettings)
    # What the BioTip's stereo tracker adds: marker noise, lost markers, one frame of latency.
    tracking: MarkerTrackingSettings = field(default_factory=MarkerTrackingSettings)

    def validate(self) -> None:
        syringe_spec(self.syringe_ml)
        check_choice("start", self.start, START_MODES)
        if self.mode not in MODES:
            raise ValueError(f"unknown mode {self.mode!r}; allowed: {list(MODES)}")
        self.servo.validate()
        self.tracking.validate()
        self.pose_range.validate()
        self.pose_offset.validate()
        check_friction("thumb_rest_friction", self.thumb_rest_friction)
        for name in ("fixed_camera_hw", "tactile_hw"):
            check_image_hw(name, tuple(getattr(self, name)))


@dataclass
class StepInfo:
    t_s: float
    unstable: bool = False
    reason: str = ""


class DextacSim:
    """MuJoCo world of one episode. ``reset(seed)`` rebuilds the syringe at the seed's pose."""

    def __init__(self, config: SimConfig | None = None):
        self.config = config or SimConfig()
        self.config.validate()
        self.spec = syringe_spec(self.config.syringe_ml)
        self._renderer = None  # created on first render (headless EGL contexts are not fork-safe)
        self._view_renderer = None  # render_view: the people-sized picture, made on first use
        self._tactile_rig = None
        self.gels = {f: GelModel() for f in FINGERS}
        self.model: mujoco.MjModel | None = None
        self.reset(self.config.seed)

    # ----------------------------------------------------------------- set-up
    def reset(self, seed: int | None = None, start: str | None = None) -> None:
        if seed is not None:
            self.config.seed = seed
        if start is not None:
            check_choice("start", start, START_MODES)
            self.config.start = start
        extra = self.config.extra_syringe_offset_m
        self.pose: SyringePose = sample_pose(self.spec, self.config.seed, None if extra is None else np.asarray(extra),
                                             axis_tilt_rad=np.radians(self.config.axis_tilt_deg),
                                             pose_range=self.config.pose_range, pose_offset=self.config.pose_offset)
        model = build_model(self.spec, self.pose, thumb_rest_friction=self.config.thumb_rest_friction)
        model.actuator_gainprm[:, 0] *= self.config.servo_kp_scale
        model.actuator_biasprm[:, 1] *= self.config.servo_kp_scale
        # A stalled servo pushes as hard as the real one at its goal current, and no harder.
        torque = self.config.servo.torque_limit_nm
        model.actuator_forcerange[:] = [-torque, torque]
        if self._renderer is not None and self.model is not None:
            self._renderer.close()
            self._renderer = None
        if self._view_renderer is not None and self.model is not None:
            self._view_renderer.close()
            self._view_renderer = None
        self.model = model
        self.data = mujoco.MjData(model)
        m = model
        self._joint_qpos = np.array([m.jnt_qposadr[m.joint(j).id] for j in JOINT_NAMES])
        self._joint_dof = np.array([m.jnt_dofadr[m.joint(j).id] for j in JOINT_NAMES])
        self._act = np.array([m.actuator(j).id for j in JOINT_NAMES])
        self.kp = m.actuator_gainprm[self._act, 0].copy()
        self.lower = m.jnt_range[[m.joint(j).id for j in JOINT_NAMES], 0].copy()
        self.upper = m.jnt_range[[m.joint(j).id for j in JOINT_NAMES], 1].copy()
        self.pad_geom = {f: m.geom(f"{f}_pad").id for f in FINGERS}
        self.sensor_site = {f: m.site(f"{f}_sensor").id for f in FINGERS}
        self.tip_body = {f: m.body(f"{f}_tip").id for f in FINGERS}
        self.syringe_geoms = {m.geom(n).id for n in ("flange", "barrel", "thumb_rest", "rod")}
        self.plunger_geoms = {m.geom(n).id for n in ("thumb_rest", "rod")}
        self.thumb_rest_geom = m.geom("thumb_rest").id
        self.plunger_body = m.body("plunger").id
        self.plunger_qpos = m.jnt_qposadr[m.joint("plunger_slide").id]
        self.rail_qpos = m.jnt_qposadr[m.joint("syringe_rail").id]
        self.set_teaching(self.config.mode == "teaching")
        q0 = OPEN_HAND_Q.copy()
        self.data.qpos[self._joint_qpos] = q0
        self.data.ctrl[self._act] = q0
        mujoco.mj_forward(m, self.data)
        self.monitor = OutcomeMonitor(self)
        self.t_s = 0.0
        self.n_steps = 0
        self.unstable_reason = ""
        self._last_contacts = self._pad_contacts()
        self._markers_cache = None
        self._tactile_cache = None
        self.tracker = MarkerTracker(self.config.tracking, {f: g.reference_mm for f, g in self.gels.items()},
                                     self.config.seed)
        self.tracker.observe(self.marker_clouds())
        if self.config.start == "grasped":
            from lerobot_dextac.sim.teacher import ScriptedTeacher

            ScriptedTeacher(self).settle_grasp()

    def pad_touches(self) -> dict[str, set[int]]:
        """finger -> ids of the syringe geoms its fingertip pad touches now."""
        return {f: {c.geom for c in cs if c.geom in self.syringe_geoms} for f, cs in self._last_contacts.items()}

    def thumb_rest_contact_offset_m(self) -> float | None:
        """Where the thumb's gel touches the thumb rest: the normal-force-weighted mean distance of its
        MuJoCo contact points from the plunger axis (m), or None when the pad does not touch the rest."""
        contacts = [c for c in self._last_contacts["thumb"] if c.geom == self.thumb_rest_geom]
        if not contacts:
            return None
        bid = self.plunger_body
        origin, axis = self.data.xpos[bid], self.data.xmat[bid].reshape(3, 3)[:, 2]
        rel = np.array([c.point_m for c in contacts]) - origin
        lateral = np.linalg.norm(rel - np.outer(rel @ axis, axis), axis=1)
        weight = np.array([max(-float(c.force_on_pad_n @ c.normal_into_object), 0.0) for c in contacts])  # normal force
        if weight.sum() <= 0.0:
            return float(lateral.mean())
        return float(lateral @ weight / weight.sum())

    def set_teaching(self, teaching: bool) -> None:
        """Teaching: servos off (zero gain). Deployment: XL330-like position servos on."""
        m = self.model
        gain = 0.0 if teaching else 1.0
        m.actuator_gainprm[self._act, 0] = self.kp * gain
        m.actuator_biasprm[self._act, 1] = -self.kp * gain
        self.teaching = teaching

    # ---------------------------------------------------------------- stepping
    def step(self, q_target: np.ndarray | None = None, applied=None) -> StepInfo:
        """Advance one control step. ``q_target`` (11,) rad for the servos (clipped to the joint
        limits; ignored in teaching mode); ``applied(sim)`` is called before every substep to set
        external forces (the teacher's hands)."""
        d = self.data
        if q_target is not None and not self.teaching:
            q = np.asarray(q_target, dtype=np.float64)
            if q.shape != (11,) or not np.all(np.isfinite(q)):
                raise ValueError(f"q_target must be 11 finite joint angles (rad), got {q_target!r}")
            d.ctrl[self._act] = np.clip(q, self.lower, self.upper)
        for _ in range(SUBSTEPS):
            d.qfrc_applied[:] = 0.0
            if applied is not None:
                applied(self)
            mujoco.mj_step(self.model, d)
            # MuJoCo resets the state itself when it blows up; its warning counters tell us it did.
            bad = [w for w in _BAD_STATE_WARNINGS if d.warning[w].number > 0]
            if bad or not np.all(np.isfinite(d.qpos)) or not np.all(np.isfinite(d.qvel)):
                self.unstable_reason = "simulation unstable: NaN or huge value in the state"
                break
        self.t_s += 1.0 / CONTROL_HZ
        self.n_steps += 1
        self._markers_cache = None
        self._tactile_cache = None
        if not self.unstable_reason:
            self._last_contacts = self._pad_contacts()
            deepest = max((c.penetration_m for cs in self._last_contacts.values() for c in cs), default=0.0)
            if deepest > 0.006:
                self.unstable_reason = f"simulation unstable: pad penetration {deepest * 1000:.1f} mm"
        self.tracker.observe(self.marker_clouds())
        self.monitor.update()
        return StepInfo(t_s=self.t_s, unstable=bool(self.unstable_reason), reason=self.unstable_reason)

    # ----------------------------------------------------------------- readout
    def joint_positions(self) -> np.ndarray:
        return self.data.qpos[self._joint_qpos].copy()

    def joint_velocities(self) -> np.ndarray:
        return self.data.qvel[self._joint_dof].copy()

    @property
    def plunger_m(self) -> float:
        return float(self.data.qpos[self.plunger_qpos])

    @property
    def rail_m(self) -> float:
        return float(self.data.qpos[self.rail_qpos])

    def sensor_frame(self, finger: str) -> tuple[np.ndarray, np.ndarray]:
        sid = self.sensor_site[finger]
        return self.data.site_xpos[sid].copy(), self.data.site_xmat[sid].reshape(3, 3).copy()

    def _pad_contacts(self) -> dict[str, list[PadContact]]:
        m, d = self.model, self.data
        out: dict[str, list[PadContact]] = {f: [] for f in FINGERS}
        pad_of = {g: f for f, g in self.pad_geom.items()}
        force6 = np.zeros(6)
        for i in range(d.ncon):
            c = d.contact[i]
            g1, g2 = int(c.geom1), int(c.geom2)
            if g1 in pad_of:
                finger, other, sign = pad_of[g1], g2, 1.0
            elif g2 in pad_of:
                finger, other, sign = pad_of[g2], g1, -1.0
            else:
                continue
            if c.dist >= 0:
                continue
            mujoco.mj_contactForce(m, d, i, force6)
            frame = c.frame.reshape(3, 3)
            f_world = frame.T @ force6[:3]  # force on geom2, world frame
            normal = frame[0] * sign  # from the pad towards the other geom
            on_pad = -f_world if sign > 0 else f_world
            out[finger].append(
                PadContact(point_m=c.pos.copy(), normal_into_object=normal, penetration_m=-float(c.dist),
                           force_on_pad_n=on_pad, geom=other)
            )
        return out

    def contacts(self) -> dict[str, list[PadContact]]:
        return self._last_contacts

    def marker_clouds(self) -> dict[str, np.ndarray]:
        """The true gel surface now (the gel model's clouds, no tracking noise or delay), mm."""
        if self._markers_cache is None:
            self._markers_cache = {
                f: self.gels[f].markers(self._last_contacts[f], *self.sensor_frame(f)) for f in FINGERS
            }
        return self._markers_cache

    def tactile(self) -> dict[str, FingertipFrame]:
        """What the BioTips report: the tracked clouds (NaN where lost, one frame late by default) and
        eqs. (1)-(4) on them. Computed once per control step (the controller and the observation read the
        same frame); the dict is the caller's."""
        if self._tactile_cache is None:
            self._tactile_cache = {}
            for f, markers in self.tracker.reading()[1].items():
                r = read_markers(markers, self.gels[f].reference_mm)
                self._tactile_cache[f] = FingertipFrame(markers_mm=markers, force_n=r.force_n, cop_mm=r.cop_mm)
        return dict(self._tactile_cache)

    # ---------------------------------------------------------------- images
    def render_fixed(self) -> np.ndarray:
        h, w = self.config.fixed_camera_hw
        if self._renderer is None:
            self._renderer = mujoco.Renderer(self.model, height=h, width=w)
        self._renderer.update_scene(self.data, camera="fixed_rgb")
        return self._renderer.render().copy()

    def render_view(self, hw: tuple[int, int]) -> np.ndarray:
        """The fixed camera at ``hw`` (at most the model's 480x640 offscreen buffer), for people to watch;
        its own renderer, made on first use, so the policy's images keep their size and cost."""
        if self._view_renderer is None or (self._view_renderer.height, self._view_renderer.width) != tuple(hw):
            if self._view_renderer is not None:
                self._view_renderer.close()
            self._view_renderer = mujoco.Renderer(self.model, height=int(hw[0]), width=int(hw[1]))
        self._view_renderer.update_scene(self.data, camera="fixed_rgb")
        return self._view_renderer.render().copy()

    def render_tactile(self, clouds: dict[str, np.ndarray] | None = None) -> dict[str, dict[str, np.ndarray]]:
        from lerobot_dextac.tactile.render import StereoRig, render_stereo

        if self._tactile_rig is None:
            self._tactile_rig = StereoRig.default()
        clouds = clouds or self.marker_clouds()
        out = {}
        for f, markers in clouds.items():
            left, right = render_stereo(markers, self._tactile_rig, hw=tuple(self.config.tactile_hw))
            out[f] = {"left": left, "right": right}
        return out

    def read_state(self, images: bool | None = None) -> HandState:
        images = self.config.render_images if images is None else images
        tips = self.tactile()
        fixed = None
        if images:
            fixed = self.render_fixed()
            # The cameras saw the true gel of the reported frame; tracking noise is not in the pictures.
            for f, pair in self.render_tactile(self.tracker.reading()[0]).items():
                tips[f] = dataclasses.replace(tips[f], images=pair)  # the cached frame stays image-free
        return HandState(joints_rad=self.joint_positions(), fingertips=tips, fixed_rgb=fixed)

    def close(self) -> None:
        if self._view_renderer is not None:
            self._view_renderer.close()
            self._view_renderer = None
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None
