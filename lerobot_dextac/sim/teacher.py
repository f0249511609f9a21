"""Scripted demonstrator: plays the person of hand-by-hand teaching.

With the servos off (teaching mode), it guides each fingertip by applying a force to it, as a person
whose finger is in the fingertip sheath does: a Cartesian spring-damper pulls the fingertip along a
smooth (minimum-jerk) path to targets computed from the privileged syringe pose, and while pressing it
pushes with a chosen force along the press direction. Index and middle fingers close behind the finger
flange (needle side), the thumb lands on the centre of the thumb rest and pushes the plunger to its stop
at a steady, careful speed. The index and middle fingers hold the flange where it was gripped
(a stiff hold along the barrel axis), as a person steadies the syringe while the thumb pushes.

Forces: thumb push = breakaway + flow damping x target speed + margin; each of index/middle meets half
the thumb's push plus a margin, so the barrel does not slide in its holder.
"""

from __future__ import annotations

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
PUSH_SPEED_M_S = 0.012  # a careful human push
PUSH_MARGIN_N = 1.0  # a person pushes clearly above the breakaway force
KP_N_PER_M = 120.0
KD_NS_PER_M = 3.0
MAX_GUIDE_FORCE_N = 8.0
STANDOFF_M = 0.012  # pre-grasp distance from the contact surface
HOLD_KP_N_PER_M = 300.0  # index/middle: how firmly the person holds the flange in place
GRIP_MARGIN_N = 0.3  # each of index/middle squeezes this much over half the thumb's push


def _min_jerk(s: float) -> float:
    s = min(max(s, 0.0), 1.0)
    return s * s * s * (10 - 15 * s + 6 * s * s)


def thumb_push_n(sim: DextacSim) -> float:
    """The teacher's full thumb push for this syringe, N."""
    spec = sim.spec
    return spec.breakaway_n + spec.flow_damping_ns_per_m * PUSH_SPEED_M_S + PUSH_MARGIN_N


class ScriptedTeacher:
    """Call :meth:`apply` before every physics substep (``sim.step(applied=teacher.apply)``)."""

    def __init__(self, sim: DextacSim):
        self.sim = sim
        self.thumb_push_n = thumb_push_n(sim)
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
        rest_centre = origin + axis * (-spec.rest_gap_m + sim.plunger_m)
        off = spec.finger_offset_m
        return {
            "thumb": (rest_centre, axis),
            "index": (origin + rot[:, 0] * off, -axis),
            "middle": (origin - rot[:, 0] * off, -axis),
        }

    def phase(self) -> str:
        t = self.sim.t_s - self.t0
        if t < APPROACH_S:
            return "approach"
        if t < APPROACH_S + CLOSE_S:
            return "close"
        if t < APPROACH_S + CLOSE_S + SETTLE_S:
            return "grip"
        return "push"

    def thumb_along_n(self, t: float) -> float:
        """The thumb's push along the barrel axis at episode time ``t``: light in the grip phase, then a
        smooth ramp to the full push."""
        if self.phase() != "push":
            return 0.4
        if self.push_t0 is None:
            self.push_t0 = t
        return 0.4 + _min_jerk((t - self.push_t0) / 0.6) * (self.thumb_push_n - 0.4)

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
                s = _min_jerk(t / APPROACH_S)
                goal = (1 - s) * self.start_centre[f] + s * (centre_goal - press * STANDOFF_M)
                force = KP_N_PER_M * (goal - centre) - KD_NS_PER_M * vel
            elif phase == "close":
                s = _min_jerk((t - APPROACH_S) / CLOSE_S)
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
                    along = max(0.2, 0.5 * self.thumb_along_n(t) + GRIP_MARGIN_N + hold)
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

