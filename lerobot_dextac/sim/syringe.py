"""Parameterized syringes of the DexTac task (20, 30, 50, 60 mL) and the randomization of their pose.

Syringe frame S (metres): origin at the centre of the finger flange's distal face (the face the index
and middle fingers press on, needle side), +z along the barrel axis towards the needle. The plunger's
thumb rest face starts at z = -rest_gap_m and travels +z by ``stroke_m`` to its stop.

Figures chosen and why (each with its source in docs/physics.md, "Every figure of the syringe task"):
- inner diameters 19.1 / 21.7 / 26.7 mm for 20 / 30 / 50 mL are BD Plastipak's (KD Scientific / Harvard
  Apparatus charts; 26.7 mm is BD's 60 mL bore, taken for 50 mL); 60 mL's 29.0 mm is an estimate between
  Braun Omnifix 50 mL (29.2) and Terumo 60 mL (29.7). The paper does not name its syringes' make;
- the wall gives the outer diameters of the open syringe-actuator project (uwo-fast/syringe-actuator):
  20.9 mm measured on a 20 mL syringe (0.95 mm wall), 23.77 mm quoted for 30 mL (1.04 mm), 29.5 mm for
  50/60 mL (1.4 mm on the 26.7 mm bore; the same 1.4 mm wall on the modelled 60 mL bore, an estimate);
- the thumb press is a flat disc with a square edge: 20.9 x 1.4 mm measured (20 mL), 26.0 x 1.8 and
  31.0 x 2.0 mm (30 and 50 mL, that project's estimates), and for 60 mL 33.3 x 2.0 mm, the 50/60 mL
  figure widened by the modelled barrel's 2.3 mm larger outer diameter (an estimate). Flat, because no
  source for a ribbed or dished shape was found and a flat disc neither centres the thumb nor pushes it
  off; an earlier 3 mm dome smaller than the barrel was itself the slip mechanism;
- the finger flange: 36.3 x 24.2 x 1.6 mm measured (20 mL), 44 x 27.5 x 1.8 and 53 x 33.2 x 2.2 mm
  (30 and 50 mL, estimates of the same project), 55.3 x 35.5 x 2.2 mm for 60 mL (widened as the press).
  A 10 mm BioTip beside the barrel has its centre at least the barrel's radius plus 10 mm off the axis,
  and the flanges reach at most 1.8 mm further, so the index and middle fingers press at the flange's
  edge (a real fingertip of that size would too);
- the plunger stroke is a part fill (26-32 mm): the GX11's thumb can travel about 35 mm along the
  barrel axis while it opposes the index and middle fingers, so a full 30 mL stroke (81 mm) is out of
  its reach, as it is for the real hand;
- breakaway (Coulomb) stiction 1.6-2.2 N and flow damping 20-35 N·s/m are scaled to what the weak
  XL330 fingers can push (0.52 N·m stall torque) while staying above what a position servo at the
  taught angles produces (see sim-notes: too little force on plain replay). Bigger stoppers rub more.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from lerobot_dextac.task_settings import SYRINGE_SIZES_ML


@dataclass(frozen=True)
class SyringeSpec:
    size_ml: int
    barrel_inner_radius_m: float
    barrel_wall_m: float
    barrel_length_m: float
    flange_half_width_m: float  # across the finger grip (the hand's x axis)
    flange_half_depth_m: float
    flange_thickness_m: float
    rest_radius_m: float  # thumb press disc (flat, square edge)
    rest_thickness_m: float
    rod_radius_m: float
    rest_gap_m: float  # thumb rest face to flange distal face at the start (plunger drawn back)
    stroke_m: float  # plunger travel to its stop
    breakaway_n: float  # plunger Coulomb friction (frictionloss of the plunger slide)
    flow_damping_ns_per_m: float  # viscous resistance of the fluid through the needle
    barrel_mass_kg: float
    plunger_mass_kg: float

    @property
    def barrel_outer_radius_m(self) -> float:
        return self.barrel_inner_radius_m + self.barrel_wall_m

    @property
    def finger_offset_m(self) -> float:
        """Lateral distance of the index/middle contact points from the axis: beside the barrel."""
        return self.barrel_outer_radius_m + 0.0115


SYRINGES: dict[int, SyringeSpec] = {
    20: SyringeSpec(
        size_ml=20, barrel_inner_radius_m=0.00955, barrel_wall_m=0.00095, barrel_length_m=0.042,
        flange_half_width_m=0.01815, flange_half_depth_m=0.0121, flange_thickness_m=0.0016, rest_radius_m=0.01045,
        rest_thickness_m=0.0014, rod_radius_m=0.0035, rest_gap_m=0.046, stroke_m=0.026, breakaway_n=1.6,
        flow_damping_ns_per_m=20.0, barrel_mass_kg=0.012, plunger_mass_kg=0.006,
    ),
    30: SyringeSpec(
        size_ml=30, barrel_inner_radius_m=0.01085, barrel_wall_m=0.00104, barrel_length_m=0.044,
        flange_half_width_m=0.022, flange_half_depth_m=0.01375, flange_thickness_m=0.0018, rest_radius_m=0.013,
        rest_thickness_m=0.0018, rod_radius_m=0.0035, rest_gap_m=0.047, stroke_m=0.028, breakaway_n=1.8,
        flow_damping_ns_per_m=25.0, barrel_mass_kg=0.015, plunger_mass_kg=0.007,
    ),
    50: SyringeSpec(
        size_ml=50, barrel_inner_radius_m=0.01335, barrel_wall_m=0.0014, barrel_length_m=0.046,
        flange_half_width_m=0.0265, flange_half_depth_m=0.0166, flange_thickness_m=0.0022, rest_radius_m=0.0155,
        rest_thickness_m=0.0020, rod_radius_m=0.0040, rest_gap_m=0.048, stroke_m=0.030, breakaway_n=2.0,
        flow_damping_ns_per_m=30.0, barrel_mass_kg=0.022, plunger_mass_kg=0.009,
    ),
    60: SyringeSpec(
        size_ml=60, barrel_inner_radius_m=0.01450, barrel_wall_m=0.0014, barrel_length_m=0.048,
        flange_half_width_m=0.02765, flange_half_depth_m=0.01775, flange_thickness_m=0.0022, rest_radius_m=0.01665,
        rest_thickness_m=0.0020, rod_radius_m=0.0040, rest_gap_m=0.049, stroke_m=0.032, breakaway_n=2.2,
        flow_damping_ns_per_m=35.0, barrel_mass_kg=0.026, plunger_mass_kg=0.010,
    ),
}
SIZES_ML: tuple[int, ...] = SYRINGE_SIZES_ML
assert tuple(SYRINGES) == SIZES_ML, "task_settings.SYRINGE_SIZES_ML and the modelled syringes must agree"


def syringe_spec(size_ml: int) -> SyringeSpec:
    try:
        return SYRINGES[int(size_ml)]
    except (KeyError, TypeError, ValueError):
        raise ValueError(f"unknown syringe size {size_ml!r} mL; allowed sizes: {list(SIZES_ML)}") from None


# Nominal pose of the syringe frame in the hand base frame: the axis tilts 25 degrees down from the
# fingers' direction (+y) so that the thumb and the flexed index/middle fingers face each other along it
# (the thumb's axis then leans 15-21 degrees off the plunger axis while it pushes).
AXIS_TILT_RAD = np.radians(25.0)


def nominal_axis(axis_tilt_rad: float = AXIS_TILT_RAD) -> np.ndarray:
    """Unit barrel axis (towards the needle) tilted ``axis_tilt_rad`` down from the fingers' +y."""
    return np.array([0.0, np.cos(axis_tilt_rad), -np.sin(axis_tilt_rad)])


NOMINAL_AXIS = nominal_axis()
NOMINAL_REST_FACE = np.array([0.0, 0.080, 0.080])  # thumb rest face centre at the start, m

MAX_EXTRA_OFFSET_M = 0.012  # largest extra offset a caller may add (keeps the syringe reachable)
MAX_POSE_RANGE_MM = 12.0  # largest translation half-width of the randomization (the same reach limit)
MAX_ROLL_RANGE_DEG = 30.0


@dataclass(frozen=True)
class SyringePoseRange:
    """Half-widths of the per-seed uniform randomization of the syringe pose around the nominal one.

    The paper says only that the syringe pose "is randomized across trials", with no range; these are
    estimates, chosen so that every pose stays graspable by the scripted teacher and inside the thumb's
    reach, with the thumb landing off the press's centre by a few millimetres (docs/physics.md, "Syringe
    pose"). Set per run with ``--env.pose_range.<field>=...`` (eval) or ``SimConfig.pose_range``.
    """

    # Across the finger flange (the hand's x axis): a syringe set down in the holder by a person lands a
    # few mm off; +-4 mm, about a third of the 30 mL press's 13 mm radius.
    lateral_mm: float = 4.0
    # Along the third axis (towards the palm): +-3 mm, the play of a syringe in a clip.
    normal_mm: float = 3.0
    # Along the barrel axis: +-3 mm; the teacher finds the flange wherever it is along the axis.
    axial_mm: float = 3.0
    # Roll of the flange about the barrel axis: +-8 degrees, a flange set down not quite square to the hand.
    roll_deg: float = 8.0

    def validate(self) -> None:
        for name in ("lateral_mm", "normal_mm", "axial_mm"):
            v = getattr(self, name)
            if not (isinstance(v, (int, float)) and np.isfinite(v) and 0.0 <= v <= MAX_POSE_RANGE_MM):
                raise ValueError(f"pose_range.{name} must be in [0, {MAX_POSE_RANGE_MM:g}] mm, got {v!r}")
        if not (
            isinstance(self.roll_deg, (int, float))
            and np.isfinite(self.roll_deg)
            and 0.0 <= self.roll_deg <= MAX_ROLL_RANGE_DEG
        ):
            raise ValueError(
                f"pose_range.roll_deg must be in [0, {MAX_ROLL_RANGE_DEG:g}] degrees, got {self.roll_deg!r}"
            )


@dataclass(frozen=True)
class SyringePoseOffset:
    """A fixed shift of every seed's syringe pose, in the directions of :class:`SyringePoseRange` (lateral: across
    the flange, normal: towards the palm, axial: along the barrel; roll about the barrel axis). Zero by default;
    the robustness suite moves the syringe by it (``--env.pose_offset.lateral_mm=6``) while each seed keeps its
    own draw within the range, so two offsets compare the same syringes moved. Not physics: a robustness point
    states its offset in every outcome record instead of getting its own physics version."""

    lateral_mm: float = 0.0
    normal_mm: float = 0.0
    axial_mm: float = 0.0
    roll_deg: float = 0.0

    def validate(self) -> None:
        values = (self.lateral_mm, self.normal_mm, self.axial_mm, self.roll_deg)
        if not all(isinstance(v, (int, float)) and not isinstance(v, bool) and np.isfinite(v) for v in values):
            raise ValueError(f"pose_offset fields must be finite numbers, got {self!r}")
        shift_mm = float(np.linalg.norm(values[:3]))
        if shift_mm > MAX_EXTRA_OFFSET_M * 1000.0:
            raise ValueError(
                f"pose_offset (lateral, normal, axial) = {values[:3]!r} mm is {shift_mm:.1f} mm long; at most "
                f"{MAX_EXTRA_OFFSET_M * 1000.0:g} mm keeps the syringe in the hand's reach"
            )
        if abs(self.roll_deg) > MAX_ROLL_RANGE_DEG:
            raise ValueError(f"pose_offset.roll_deg must be in [-{MAX_ROLL_RANGE_DEG:g}, {MAX_ROLL_RANGE_DEG:g}] "
                             f"degrees, got {self.roll_deg!r}")

    def as_dict(self) -> dict[str, float]:
        return {"lateral_mm": float(self.lateral_mm), "normal_mm": float(self.normal_mm),
                "axial_mm": float(self.axial_mm), "roll_deg": float(self.roll_deg)}


@dataclass(frozen=True)
class SyringePose:
    """Placement of the syringe frame S in the hand base frame."""

    origin_m: np.ndarray  # (3,)
    rotation: np.ndarray  # (3, 3), columns = S axes in the base frame

    @property
    def axis(self) -> np.ndarray:
        return self.rotation[:, 2]


def _frame_from_axis(axis: np.ndarray, roll_rad: float) -> np.ndarray:
    z = axis / np.linalg.norm(axis)
    x0 = np.array([1.0, 0.0, 0.0])
    x0 = x0 - z * (x0 @ z)
    x0 /= np.linalg.norm(x0)
    y0 = np.cross(z, x0)
    x = np.cos(roll_rad) * x0 + np.sin(roll_rad) * y0
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=1)


def sample_pose(
    spec: SyringeSpec,
    seed: int,
    extra_offset_m: np.ndarray | None = None,
    axis_tilt_rad: float = AXIS_TILT_RAD,
    pose_range: SyringePoseRange | None = None,
    pose_offset: SyringePoseOffset | None = None,
) -> SyringePose:
    """The syringe pose of episode ``seed``: nominal pose plus a seeded uniform perturbation within
    ``pose_range`` (None: the defaults). The same seed draws the same four numbers whatever the range, so a
    range only scales where each seed's syringe sits.

    ``extra_offset_m`` (3,) adds a fixed offset in the base frame (the physics check's sensitivity sweep
    uses it to move the syringe further from where a demonstration had it). ``axis_tilt_rad`` tilts the
    nominal axis (sensitivity sweeps; the default is the scene's). ``pose_offset`` shifts and rolls the drawn
    pose by fixed amounts in the range's own directions (robustness points; None: no shift).
    """
    if not isinstance(seed, (int, np.integer)) or isinstance(seed, bool) or not 0 <= int(seed) < 2**31:
        raise ValueError(f"seed must be an integer in [0, 2**31), got {seed!r}")
    rng = np.random.default_rng(int(seed))
    r = pose_range if pose_range is not None else SyringePoseRange()
    r.validate()
    axis = nominal_axis(axis_tilt_rad)
    rotation0 = _frame_from_axis(axis, 0.0)
    lateral, normal, axial = rotation0[:, 0], rotation0[:, 1], rotation0[:, 2]
    offset = (
        rng.uniform(-1, 1) * (r.lateral_mm / 1000.0) * lateral
        + rng.uniform(-1, 1) * (r.normal_mm / 1000.0) * normal
        + rng.uniform(-1, 1) * (r.axial_mm / 1000.0) * axial
    )
    roll = rng.uniform(-1, 1) * np.radians(r.roll_deg)
    if pose_offset is not None:
        pose_offset.validate()
        offset = offset + (
            pose_offset.lateral_mm * lateral + pose_offset.normal_mm * normal + pose_offset.axial_mm * axial
        ) / 1000.0
        roll = roll + np.radians(pose_offset.roll_deg)
    if extra_offset_m is not None:
        extra = np.asarray(extra_offset_m, dtype=np.float64)
        if extra.shape != (3,) or not np.all(np.isfinite(extra)) or np.linalg.norm(extra) > MAX_EXTRA_OFFSET_M:
            raise ValueError(
                f"extra syringe offset {extra_offset_m!r} must be a finite 3-vector of norm <= {MAX_EXTRA_OFFSET_M} m"
            )
        offset = offset + extra
    origin = NOMINAL_REST_FACE + spec.rest_gap_m * axis + offset
    return SyringePose(origin_m=origin, rotation=_frame_from_axis(axis, roll))
