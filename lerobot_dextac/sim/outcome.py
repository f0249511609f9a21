"""Outcome of an injection episode, as the DexTac paper defines it, measured from the physics.

- Failure: the plunger was not actuated within 15 s, or the syringe slipped from the grasp (the barrel
  slid along its holder by more than ``SLIP_LIMIT_M`` after the grasp closed), or the simulation went
  unstable;
- Partial: the plunger moved but did not reach its stop, or the thumb slipped off during the push (its
  fingertip left the plunger, or its dome centre slid out past the thumb rest's rim), or
  another finger lost the syringe then;
- Success: the plunger reached its stop with no finger losing contact with the syringe.

Nothing here decides what happens: contacts, plunger travel and barrel slip are read from MuJoCo's state
after each control step; the monitor only records and classifies them.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field
from typing import TYPE_CHECKING

from lerobot_dextac.features import FINGERS

if TYPE_CHECKING:
    from lerobot_dextac.sim.world import DextacSim

FAILURE, PARTIAL, SUCCESS = "failure", "partial", "success"
OUTCOMES = (FAILURE, PARTIAL, SUCCESS)
ACTUATED_M = 0.002  # plunger travel that counts as actuated
FULL_FRACTION = 0.97  # of the stroke: at the stop
SLIP_LIMIT_M = 0.006  # barrel travel along its holder after the grasp closed
LOST_CONTACT_STEPS = 6  # consecutive control steps (0.2 s) without contact = contact lost
FULL_HOLD_STEPS = 5  # the plunger stays at its stop this long before success is final


@dataclass
class Outcome:
    outcome: str
    reason: str
    plunger_fraction: float
    barrel_slip_mm: float
    t_s: float
    thumb_max_offset_mm: float  # furthest the thumb's dome centre got from the plunger axis while touching it
    lost_contact: dict[str, bool] = field(default_factory=dict)

    def to_dict(self) -> dict:
        return asdict(self)


class OutcomeMonitor:
    def __init__(self, sim: DextacSim):
        self.sim = sim
        self.grasp_rail_m: float | None = None
        self.push_started = False
        self.max_plunger_m = 0.0
        self.max_slip_m = 0.0
        self.no_contact_steps = {f: 0 for f in FINGERS}
        self.lost = {f: False for f in FINGERS}
        self.full_steps = 0
        self.thumb_max_offset_m = 0.0
        self.unstable = ""

    def in_contact(self) -> dict[str, bool]:
        """Whether each fingertip (its sensor pad) touches the syringe; for the thumb, the plunger.
        A thumb whose pad has slid off the rest has slipped off, even if its knuckle still pushes."""
        touches = self.sim.pad_touches()
        plunger = self.sim.plunger_geoms
        out = {f: bool(touches[f] & plunger) if f == "thumb" else bool(touches[f]) for f in FINGERS}
        if out["thumb"] and self.sim.thumb_offset_m() > self.sim.spec.rest_radius_m:
            out["thumb"] = False  # the fingertip has slid past the rim: touching only the rest's edge
        return out

    def update(self) -> None:
        sim = self.sim
        if sim.unstable_reason:
            self.unstable = sim.unstable_reason
            return
        touching = self.in_contact()
        if sim.pad_touches()["thumb"] & sim.plunger_geoms:
            self.thumb_max_offset_m = max(self.thumb_max_offset_m, sim.thumb_offset_m())
        plunger = sim.plunger_m
        self.max_plunger_m = max(self.max_plunger_m, plunger)
        if self.grasp_rail_m is None and all(touching.values()):
            self.grasp_rail_m = sim.rail_m
        if self.grasp_rail_m is not None:
            self.max_slip_m = max(self.max_slip_m, abs(sim.rail_m - self.grasp_rail_m))
        if plunger > ACTUATED_M:
            self.push_started = True
        at_stop = plunger >= FULL_FRACTION * sim.spec.stroke_m
        if self.push_started and not at_stop:
            for f in FINGERS:
                self.no_contact_steps[f] = 0 if touching[f] else self.no_contact_steps[f] + 1
                if self.no_contact_steps[f] >= LOST_CONTACT_STEPS:
                    self.lost[f] = True
        self.full_steps = self.full_steps + 1 if at_stop else 0

    @property
    def done(self) -> bool:
        """True once the outcome can no longer change (the episode may stop early)."""
        return bool(self.unstable) or self.max_slip_m > SLIP_LIMIT_M or self.full_steps >= FULL_HOLD_STEPS

    def result(self) -> Outcome:
        sim = self.sim
        frac = self.max_plunger_m / sim.spec.stroke_m
        slip_mm = self.max_slip_m * 1000.0
        common = dict(plunger_fraction=round(frac, 4), barrel_slip_mm=round(slip_mm, 2), t_s=round(sim.t_s, 3),
                      thumb_max_offset_mm=round(self.thumb_max_offset_m * 1000.0, 2), lost_contact=dict(self.lost))
        if self.unstable:
            return Outcome(FAILURE, self.unstable, **common)
        if self.max_slip_m > SLIP_LIMIT_M:
            return Outcome(FAILURE, f"syringe slipped from the grasp ({slip_mm:.1f} mm)", **common)
        if not self.push_started:
            return Outcome(FAILURE, f"plunger not actuated within {sim.t_s:.1f} s", **common)
        if self.lost["thumb"]:
            return Outcome(PARTIAL, "thumb slipped off the plunger during the push", **common)
        lost_others = [f for f in FINGERS if self.lost[f]]
        if lost_others:
            return Outcome(PARTIAL, f"{', '.join(lost_others)} lost contact during the push", **common)
        if frac >= FULL_FRACTION:
            return Outcome(SUCCESS, "plunger fully depressed, all fingers in contact", **common)
        return Outcome(PARTIAL, f"plunger depressed {100 * frac:.0f}% of its stroke", **common)


def classify(sim: DextacSim) -> Outcome:
    return sim.monitor.result()
