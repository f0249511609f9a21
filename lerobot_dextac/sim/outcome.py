"""Outcome of an injection episode, as the DexTac paper defines it, measured from the physics.

- Failure: the plunger was not actuated within the time limit, or the syringe slipped from the grasp (the
  barrel slid along its holder by more than ``SLIP_LIMIT_M`` after the grasp closed), or the simulation
  went unstable;
- Partial: the plunger moved but did not reach its stop, or a finger lost contact during the push. For
  the thumb that means its gel pad stopped touching the thumb rest for ``LOST_CONTACT_STEPS``, or its
  contact point (MuJoCo's contacts of the pad with the rest) sat at the rest's edge that long;
- Success: the plunger reached its stop with every finger still in contact.

Nothing here decides what happens: contacts, plunger travel and barrel slip are read from MuJoCo's state
after each control step; the monitor only records and classifies them. The record keeps the path of the
thumb's contact point (its distance from the plunger axis, every control step) and the first event that
decided the outcome, so a person can check the label against the video.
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
# A thumb contact point this close to the rest's rim is on its edge: the pad is rolling off the rest.
REST_EDGE_MARGIN_M = 0.0005


@dataclass
class Outcome:
    outcome: str
    reason: str
    plunger_fraction: float
    barrel_slip_mm: float
    t_s: float
    thumb_max_offset_mm: float  # furthest the thumb's contact point on the rest got from the plunger axis
    lost_contact: dict[str, bool] = field(default_factory=dict)
    decided_by: str = ""  # the first event that decided the outcome, with its time
    # The thumb's contact point on the rest, distance from the plunger axis (mm) per control step; None
    # where the pad did not touch the rest.
    thumb_contact_offset_mm: list[float | None] = field(default_factory=list)
    physics_version: str = ""  # sim.physics_version of the episode's physics: results of two never share a table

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
        self.lost_t_s = {f: None for f in FINGERS}
        self.full_steps = 0
        self.stop_t_s: float | None = None
        self.slip_t_s: float | None = None
        self.thumb_max_offset_m = 0.0
        self.thumb_path_mm: list[float | None] = []
        self.unstable = ""
        self.unstable_t_s: float | None = None

    def in_contact(self, thumb_offset_m: float | None) -> dict[str, bool]:
        """Whether each fingertip's gel pad touches the syringe (MuJoCo contacts); for the thumb, whether
        its contact point on the thumb rest (``thumb_offset_m`` from the axis, None: no contact) lies
        away from the rest's edge."""
        touches = self.sim.pad_touches()
        out = {f: bool(touches[f]) for f in FINGERS if f != "thumb"}
        out["thumb"] = thumb_offset_m is not None and thumb_offset_m < self.sim.spec.rest_radius_m - REST_EDGE_MARGIN_M
        return out

    def update(self) -> None:
        sim = self.sim
        if sim.unstable_reason:
            if not self.unstable:
                self.unstable, self.unstable_t_s = sim.unstable_reason, sim.t_s
            return
        offset = sim.thumb_rest_contact_offset_m()
        touching = self.in_contact(offset)
        self.thumb_path_mm.append(None if offset is None else round(offset * 1000.0, 2))
        if offset is not None:
            self.thumb_max_offset_m = max(self.thumb_max_offset_m, offset)
        plunger = sim.plunger_m
        self.max_plunger_m = max(self.max_plunger_m, plunger)
        if self.grasp_rail_m is None and all(touching.values()):
            self.grasp_rail_m = sim.rail_m
        if self.grasp_rail_m is not None:
            self.max_slip_m = max(self.max_slip_m, abs(sim.rail_m - self.grasp_rail_m))
            if self.max_slip_m > SLIP_LIMIT_M and self.slip_t_s is None:
                self.slip_t_s = sim.t_s
        if plunger > ACTUATED_M:
            self.push_started = True
        at_stop = plunger >= FULL_FRACTION * sim.spec.stroke_m
        if self.push_started and not at_stop:
            for f in FINGERS:
                self.no_contact_steps[f] = 0 if touching[f] else self.no_contact_steps[f] + 1
                if self.no_contact_steps[f] >= LOST_CONTACT_STEPS and not self.lost[f]:
                    self.lost[f], self.lost_t_s[f] = True, sim.t_s
        self.full_steps = self.full_steps + 1 if at_stop else 0
        if at_stop and self.stop_t_s is None:
            self.stop_t_s = sim.t_s

    @property
    def done(self) -> bool:
        """True once the outcome can no longer change (the episode may stop early)."""
        return bool(self.unstable) or self.max_slip_m > SLIP_LIMIT_M or self.full_steps >= FULL_HOLD_STEPS

    def result(self) -> Outcome:
        sim = self.sim
        frac = self.max_plunger_m / sim.spec.stroke_m
        slip_mm = self.max_slip_m * 1000.0
        from lerobot_dextac.sim.physics_version import physics_version

        config = getattr(sim, "config", None)  # a stand-in world without one: no version
        common = dict(
            physics_version=physics_version(config) if config is not None else "",
            plunger_fraction=round(frac, 4),
            barrel_slip_mm=round(slip_mm, 2),
            t_s=round(sim.t_s, 3),
            thumb_max_offset_mm=round(self.thumb_max_offset_m * 1000.0, 2),
            lost_contact=dict(self.lost),
            thumb_contact_offset_mm=list(self.thumb_path_mm),
        )
        if self.unstable:
            return Outcome(FAILURE, self.unstable, decided_by=f"unstable at {self.unstable_t_s:.2f} s", **common)
        if self.max_slip_m > SLIP_LIMIT_M:
            return Outcome(
                FAILURE,
                f"syringe slipped from the grasp ({slip_mm:.1f} mm)",
                decided_by=f"barrel slid past {SLIP_LIMIT_M * 1000:.0f} mm at {self.slip_t_s:.2f} s",
                **common,
            )
        if not self.push_started:
            return Outcome(
                FAILURE,
                f"plunger not actuated within {sim.t_s:.1f} s",
                decided_by=f"time limit at {sim.t_s:.2f} s",
                **common,
            )
        lost = sorted((t, f) for f, t in self.lost_t_s.items() if t is not None)
        if lost:
            t, first = lost[0]
            why = (
                "the thumb's pad left the thumb rest (or sat on its edge)"
                if first == "thumb"
                else f"{first} lost contact"
            )
            decided = f"{why} for {LOST_CONTACT_STEPS} steps, at {t:.2f} s"
            if self.lost["thumb"]:
                return Outcome(PARTIAL, "thumb slipped off the plunger during the push", decided_by=decided, **common)
            others = [f for f in FINGERS if self.lost[f]]
            return Outcome(PARTIAL, f"{', '.join(others)} lost contact during the push", decided_by=decided, **common)
        if frac >= FULL_FRACTION:
            return Outcome(
                SUCCESS,
                "plunger fully depressed, all fingers in contact",
                decided_by=f"plunger reached its stop at {self.stop_t_s:.2f} s",
                **common,
            )
        return Outcome(
            PARTIAL,
            f"plunger depressed {100 * frac:.0f}% of its stroke",
            decided_by=f"time limit at {sim.t_s:.2f} s",
            **common,
        )

