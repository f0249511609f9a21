"""Scripted demonstrator: plays the person of hand-by-hand teaching.

With the servos off (teaching mode), it guides each fingertip by applying a force to it, as a person
whose finger is in the fingertip sheath does: a Cartesian spring-damper pulls the fingertip along a
smooth (minimum-jerk) path to targets computed from the privileged syringe pose, and while pressing it
pushes with a chosen force along the press direction. Index and middle fingers close behind the finger
flange (needle side), the thumb lands on the centre of the thumb rest and pushes the plunger to its stop
at a steady, careful speed. The index and middle fingers hold the flange where it was gripped
(a stiff hold along the barrel axis), as a person steadies the syringe while the thumb pushes.

Like a person, each demonstration differs (:class:`TeacherStyle`, drawn per seed; ``SimConfig.
teacher_variation=False`` gives the nominal one): where the thumb lands on the thumb press and where the
fingers close on the flange (a few mm), how fast the person moves and pushes, how firmly they squeeze.
The person does not know the syringe's friction: the thumb's push is regulated on the plunger's speed
that the person sees (a PI loop from a light touch up to the person's strongest push), not computed
from hidden syringe parameters. Each of index/middle meets half the thumb's push plus a margin, so the
barrel does not slide in its holder.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from lerobot_dextac.features import FINGERS
from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM

if TYPE_CHECKING:
    from lerobot_dextac.sim.world import DextacSim

APPROACH_S = 1.4
CLOSE_S = 0.7
SETTLE_S = 0.5
# A person presses a 26-32 mm part-filled stroke home in one to two seconds. The paper's 0.5 degree sample
# filter keeps only frames that move at least that much, which such a push does (about 0.6-1.2 degrees of
# thumb joint per frame); a slower push would be filtered out with the still frames.
PUSH_SPEED_M_S = 0.022
KP_N_PER_M = 120.0
KD_NS_PER_M = 3.0
MAX_GUIDE_FORCE_N = 8.0
STANDOFF_M = 0.012  # pre-grasp distance from the contact surface
HOLD_KP_N_PER_M = 300.0  # index/middle: how firmly the person holds the flange in place
GRIP_MARGIN_N = 0.3  # each of index/middle squeezes this much over half the thumb's push


@dataclass(frozen=True)
class TeacherStyle:
    """How one person teaches one demonstration (all drawn per seed by :meth:`draw`)."""

    approach_s: float = APPROACH_S
    close_s: float = CLOSE_S
    settle_s: float = SETTLE_S
    push_speed_m_s: float = PUSH_SPEED_M_S  # the plunger speed the person aims at
    max_push_n: float = 6.0  # the strongest thumb push this person gives
    grip_margin_n: float = GRIP_MARGIN_N  # each of index/middle over half the thumb's push
    thumb_offset_m: tuple[float, float] = (0.0, 0.0)  # where the thumb lands, in the press's x, y
    finger_offset_m: float = 0.0  # where index/middle close, along the flange (+ away from the axis)

    @classmethod
    def draw(cls, seed: int) -> TeacherStyle:
        """A person's style for demonstration ``seed`` (its own random stream, not the pose's)."""
        rng = np.random.default_rng([int(seed), 0x7EAC])
        r = rng.uniform(0.0, 0.0025)  # thumb within 2.5 mm of the press centre
        a = rng.uniform(0.0, 2.0 * np.pi)
        return cls(
            approach_s=float(rng.uniform(1.1, 1.8)), close_s=float(rng.uniform(0.5, 0.9)),
            settle_s=float(rng.uniform(0.3, 0.7)), push_speed_m_s=float(rng.uniform(0.016, 0.030)),
            max_push_n=float(rng.uniform(4.5, 7.0)), grip_margin_n=float(rng.uniform(0.2, 0.6)),
            thumb_offset_m=(float(r * np.cos(a)), float(r * np.sin(a))),
            finger_offset_m=float(rng.uniform(-0.0015, 0.0015)),
        )


PUSH_KP_N_PER_M_S = 60.0  # the person's push correction per m/s of plunger speed error
PUSH_KI_N_PER_M = 400.0  # and per metre of accumulated lag (they keep pressing harder while it lags)
PUSH_TAU_S = 0.15  # a hand's force changes smoothly: first-order lag of the push
PUSH_RAMP_S = 0.4  # the target speed ramps up over this long
LIGHT_TOUCH_N = 0.4


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


class ScriptedTeacher:
    """Call :meth:`apply` before every physics substep (``sim.step(applied=teacher.apply)``)."""

    def __init__(self, sim: DextacSim, style: TeacherStyle | None = None):
        self.sim = sim
        if style is None:
            vary = getattr(sim.config, "teacher_variation", True)
            style = TeacherStyle.draw(sim.config.seed) if vary else TeacherStyle()
        self.style = style
        self._push_n = LIGHT_TOUCH_N
        self._lag_m = 0.0
        self._push_t_s: float | None = None
        self.t0 = sim.t_s
        self.start_centre = {f: sim.sensor_frame(f)[0] for f in FINGERS}
        self.anchor: dict[str, np.ndarray] = {}
        m = sim.model
        self._jac = np.zeros((3, m.nv))
        self.push_t0: float | None = None

    # Contact targets in the world frame, from the syringe's current pose (privileged information).
    def targets(self) -> dict[str, tuple[np.ndarray, np.ndarray]]:
        """finger -> (contact point on the syringe, press direction), world frame."""
        sim, spec = self.sim, self.sim.spec
        d = sim.data
        bid = sim.model.body("syringe").id
        origin = d.xpos[bid].copy()
        rot = d.xmat[bid].reshape(3, 3)
        axis = rot[:, 2]
        dx, dy = self.style.thumb_offset_m
        rest_point = origin + axis * (-spec.rest_gap_m + sim.plunger_m) + rot[:, 0] * dx + rot[:, 1] * dy
        off = spec.finger_offset_m + self.style.finger_offset_m
        return {
            "thumb": (rest_point, axis),
            "index": (origin + rot[:, 0] * off, -axis),
            "middle": (origin - rot[:, 0] * off, -axis),
        }

    def phase(self) -> str:
        t = self.sim.t_s - self.t0
        st = self.style
        if t < st.approach_s:
            return "approach"
        if t < st.approach_s + st.close_s:
            return "close"
        if t < st.approach_s + st.close_s + st.settle_s:
            return "grip"
        return "push"

    @property
    def grasp_s(self) -> float:
        """Time from the start to the end of the grip phase (the push starts then)."""
        return self.style.approach_s + self.style.close_s + self.style.settle_s

    def thumb_along_n(self, t: float) -> float:
        """The thumb's push along the barrel axis at episode time ``t``: a light touch until the push
        phase, then what the person feels it takes to move the plunger at their speed: a PI loop on
        the plunger speed they see (a target speed ramping up smoothly), capped by their strongest push
        and smoothed like a hand's force. Updated once per control step (a person's reaction is not per
        physics substep)."""
        if self.phase() != "push":
            return LIGHT_TOUCH_N
        if self.push_t0 is None:
            self.push_t0 = t
        sim = self.sim
        if self._push_t_s != sim.t_s:  # once per control step
            dt = 0.0 if self._push_t_s is None else sim.t_s - self._push_t_s
            self._push_t_s = sim.t_s
            v_goal = self.style.push_speed_m_s * _min_jerk((t - self.push_t0) / PUSH_RAMP_S)
            v = float(sim.data.qvel[sim.model.jnt_dofadr[sim.model.joint("plunger_slide").id]])
            lag = self._lag_m + (v_goal - v) * dt
            push = LIGHT_TOUCH_N + PUSH_KP_N_PER_M_S * (v_goal - v) + PUSH_KI_N_PER_M * lag
            if LIGHT_TOUCH_N <= push <= self.style.max_push_n:
                self._lag_m = lag  # no wind-up while the push is at either of its limits
            target = float(np.clip(push, LIGHT_TOUCH_N, self.style.max_push_n))
            self._push_n += (target - self._push_n) * min(dt / PUSH_TAU_S, 1.0)
        return self._push_n

    def apply(self, sim: DextacSim) -> None:
        t = sim.t_s - self.t0
        phase = self.phase()
        targets = self.targets()
        d, m = sim.data, sim.model
        radius = DOME_RADIUS_MM / 1000.0
        for f in FINGERS:
            point, press = targets[f]
            # The teacher steers the dome centre: the gel then meets the surface at ``point`` with the
            # contact normal along ``press`` whatever the fingertip's tilt.
            centre_goal = point - press * radius
            site = sim.sensor_site[f]
            centre = d.site_xpos[site].copy()
            mujoco.mj_jacSite(m, d, self._jac, None, site)
            vel = self._jac @ d.qvel
            if phase == "approach":
                s = _min_jerk(t / self.style.approach_s)
                goal = (1 - s) * self.start_centre[f] + s * (centre_goal - press * STANDOFF_M)
                force = KP_N_PER_M * (goal - centre) - KD_NS_PER_M * vel
            elif phase == "close":
                s = _min_jerk((t - self.style.approach_s) / self.style.close_s)
                goal = centre_goal - press * STANDOFF_M * (1 - s) + press * 0.001 * s
                force = KP_N_PER_M * (goal - centre) - KD_NS_PER_M * vel
            else:
                # Pressing: spring-damper in the tangent plane, a set force along the press direction.
                err = centre_goal - centre
                err_t = err - press * (err @ press)
                vel_t = vel - press * (vel @ press)
                if f == "thumb":
                    along = self.thumb_along_n(t)
                else:
                    if f not in self.anchor:
                        self.anchor[f] = centre_goal.copy()
                    # Meet the thumb's push (half each) and hold the flange where it was gripped: more
                    # force if the syringe is pushed away, less if it comes towards the thumb.
                    hold = HOLD_KP_N_PER_M * ((centre - self.anchor[f]) @ -press)
                    along = max(0.2, 0.5 * self.thumb_along_n(t) + self.style.grip_margin_n + hold)
                force = KP_N_PER_M * err_t - KD_NS_PER_M * vel_t + along * press - 1.5 * press * (vel @ press)
            norm = np.linalg.norm(force)
            if norm > MAX_GUIDE_FORCE_N:
                force *= MAX_GUIDE_FORCE_N / norm
            mujoco.mj_applyFT(m, d, force, np.zeros(3), centre, sim.tip_body[f], d.qfrc_applied)

    def settle_grasp(self) -> None:
        """Run approach, close and grip (Experiment B start: the hand already holds the syringe)."""
        sim = self.sim
        was_teaching = sim.teaching
        sim.set_teaching(True)
        while self.phase() != "push":
            sim.step(applied=self.apply)
        q = sim.joint_positions()
        sim.set_teaching(was_teaching)
        sim.data.ctrl[sim._act] = q
        sim.t_s = 0.0
        sim.n_steps = 0
        sim.monitor.__init__(sim)

