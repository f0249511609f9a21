"""Validates MuJoCo's friction settings on the syringe task's own contact: the BioTip pad on the plunger's
polypropylene thumb rest.

MuJoCo's friction is a soft constraint: with the default pyramidal cone and ``impratio`` 1 a contact under
a steady tangential load below the friction limit creeps, and where stick turns to slip depends on the
cone's shape and impedance. Whether the thumb holds on the plunger or slides off is what the paper's CoP
control is about, so these settings are measured here rather than assumed.

The rig: the pad (the hand model's ``pad`` default: sphere, condim, friction, softness) held by three
slide joints (it translates and cannot roll, as a fingertip held by its finger) rests on a disc with the
thumb rest's contact parameters (the scene's, :func:`lerobot_dextac.sim.scene.thumb_rest_contact`), under a
normal load. The disc tilts slowly; its tilt is applied as the rotation of the load in the disc's frame
(quasi-static: the same forces, without the rotating frame's small inertial terms). Coulomb's law says
the pad sticks while tan(tilt) < mu and slides above. Two measurements per setting:

- **tilt**: the disc tilts at ``rate_deg_s`` from 5 degrees below atan(mu); the onset is the tilt at which
  the pad has slid ``SLIP_ONSET_MM`` down the disc. Required: within [atan(mu) - 0.5, atan(mu) + 1] degrees;
- **creep**: held at the tilt where the tangential load is 80 % of the friction limit, the pad must move
  less than 0.1 mm in 10 s (after 1 s to settle).

``python -m lerobot_dextac.sim.contact_check`` prints the table over the candidate settings (docs/physics.md
holds it); tests/sim/test_contact_check.py checks that the scene's own settings pass and MuJoCo's defaults do
not. Measured with MuJoCo 4.2.0: the creep under a steady load scales with 1/impratio, and the noslip pass
removes it only for condim-3 contacts; with the pad's condim 4 (torsional friction) it changes nothing.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

SLIP_ONSET_MM = 0.5  # slid this far down the disc: sliding (a stuck pad moves microns)
STICK_MARGIN_DEG = 0.5  # the onset may come this much before atan(mu) (the tilt moves on while it slides)
SLIDE_WITHIN_DEG = 1.0  # ...and at most this much after it
CREEP_LOAD_FRACTION = 0.8  # tangential load of the creep test, share of the friction limit
CREEP_TIME_S = 10.0
CREEP_LIMIT_MM = 0.1
SETTLE_S = 1.0
PAD_LOAD_N = 2.0  # normal load: the size of the taught thumb push (docs/physics.md)
TILT_RATE_DEG_S = 0.5


@dataclass(frozen=True)
class ContactSettings:
    """The MuJoCo options that decide stick and slip."""

    cone: str = "elliptic"  # "elliptic" or "pyramidal" (MuJoCo's default)
    impratio: float = 10.0  # friction-to-normal impedance ratio (MuJoCo's default 1)
    noslip_iterations: int = 0  # post-solver noslip passes (MuJoCo's default 0)
    condim: int | None = None  # contact dimension of pad and disc; None: the models' own (4: with torsion)

    def label(self) -> str:
        dims = "" if self.condim is None else f", condim {self.condim}"
        return f"{self.cone}, impratio {self.impratio:g}, noslip {self.noslip_iterations}{dims}"


MUJOCO_DEFAULTS = ContactSettings(cone="pyramidal", impratio=1.0, noslip_iterations=0)
CANDIDATES: tuple[ContactSettings, ...] = (
    MUJOCO_DEFAULTS,
    ContactSettings("pyramidal", 10.0, 0),
    ContactSettings("elliptic", 1.0, 0),
    ContactSettings("elliptic", 10.0, 0),
    ContactSettings("elliptic", 100.0, 0),
    ContactSettings("elliptic", 10.0, 3),
    ContactSettings("elliptic", 10.0, 3, condim=3),
    ContactSettings("elliptic", 1000.0, 0),
)


@dataclass
class ContactCheck:
    """What one setting gives (angles in degrees, displacements in mm)."""

    settings: ContactSettings
    friction: float
    limit_deg: float  # atan(mu)
    onset_deg: float  # tilt at which the pad had slid SLIP_ONSET_MM (nan: never within the sweep)
    slid_before_limit_mm: float  # how far it had slid when the tilt reached atan(mu) - STICK_MARGIN_DEG
    creep_mm: float  # movement in CREEP_TIME_S at CREEP_LOAD_FRACTION of the limit

    @property
    def sticks(self) -> bool:
        return bool(np.isfinite(self.onset_deg) and self.onset_deg >= self.limit_deg - STICK_MARGIN_DEG)

    @property
    def slides_in_time(self) -> bool:
        return bool(np.isfinite(self.onset_deg) and self.onset_deg <= self.limit_deg + SLIDE_WITHIN_DEG)

    @property
    def no_creep(self) -> bool:
        return self.creep_mm < CREEP_LIMIT_MM

    @property
    def passes(self) -> bool:
        return self.sticks and self.slides_in_time and self.no_creep

    def to_dict(self) -> dict:
        return {"settings": self.settings.label(), "friction": self.friction, "limit_deg": self.limit_deg,
                "onset_deg": self.onset_deg, "slid_before_limit_mm": self.slid_before_limit_mm,
                "creep_mm": self.creep_mm, "passes": self.passes}


def scene_contact_settings() -> ContactSettings:
    """The settings the syringe scene runs with (its MJCF ``<option>``)."""
    from lerobot_dextac.sim.scene import SCENE_XML

    opt = mujoco.MjSpec.from_file(str(SCENE_XML)).option
    cone = "elliptic" if opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC else "pyramidal"
    return ContactSettings(cone=cone, impratio=float(opt.impratio), noslip_iterations=int(opt.noslip_iterations))


def _rig(settings: ContactSettings, friction: float, load_n: float) -> tuple[mujoco.MjModel, int]:
    """(model, id of the pad's x slide joint) of the pad-on-disc rig."""
    from lerobot_dextac.sim.scene import HAND_XML, SCENE_XML, thumb_rest_contact

    pad = mujoco.MjSpec.from_file(str(HAND_XML)).find_default("pad").geom
    scene_opt = mujoco.MjSpec.from_file(str(SCENE_XML)).option
    spec = mujoco.MjSpec()
    spec.option.timestep = scene_opt.timestep
    spec.option.integrator = scene_opt.integrator
    cones = {"elliptic": mujoco.mjtCone.mjCONE_ELLIPTIC, "pyramidal": mujoco.mjtCone.mjCONE_PYRAMIDAL}
    spec.option.cone = cones[settings.cone]
    spec.option.impratio = settings.impratio
    spec.option.noslip_iterations = settings.noslip_iterations
    spec.option.gravity = [0.0, 0.0, 0.0]  # the load is an applied force (below)
    disc_half_thickness = 0.0015
    disc = {**thumb_rest_contact(friction), **({} if settings.condim is None else {"condim": settings.condim})}
    spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[0.03, disc_half_thickness, 0], **disc)
    radius = float(pad.size[0])
    body = spec.worldbody.add_body(name="pad", pos=[0, 0, disc_half_thickness + radius])
    for name, axis in (("x", [1, 0, 0]), ("y", [0, 1, 0]), ("z", [0, 0, 1])):
        body.add_joint(name=name, type=mujoco.mjtJoint.mjJNT_SLIDE, axis=axis)
    condim = pad.condim if settings.condim is None else settings.condim
    body.add_geom(
        type=mujoco.mjtGeom.mjGEOM_SPHERE,
        size=[radius, 0, 0],
        mass=load_n / 9.81,
        condim=condim,
        friction=pad.friction,
        priority=pad.priority,
        solref=pad.solref,
        solimp=pad.solimp,
    )
    model = spec.compile()
    return model, mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, "x")


def _push(model: mujoco.MjModel, data: mujoco.MjData, load_n: float, tilt_rad: float) -> None:
    """The load in the disc's frame at this tilt: normal into the disc, tangential along +x."""
    data.xfrc_applied[1, :3] = load_n * np.array([np.sin(tilt_rad), 0.0, -np.cos(tilt_rad)])


def check_contact(
    settings: ContactSettings,
    friction: float | None = None,
    load_n: float = PAD_LOAD_N,
    rate_deg_s: float = TILT_RATE_DEG_S,
) -> ContactCheck:
    """Tilt and creep measurements of one setting (friction: the thumb rest's by default)."""
    from lerobot_dextac.sim.scene import THUMB_REST_FRICTION
    from lerobot_dextac.task_settings import check_friction

    mu = THUMB_REST_FRICTION if friction is None else check_friction("friction", friction)
    limit = np.degrees(np.arctan(mu))
    model, jx = _rig(settings, mu, load_n)
    dt = model.opt.timestep
    qx = model.jnt_qposadr[jx]

    # Tilt sweep, from 5 degrees below the limit to 3 above (1 s settled at the start).
    data = mujoco.MjData(model)
    start = limit - 5.0
    for _ in range(int(SETTLE_S / dt)):
        _push(model, data, load_n, np.radians(start))
        mujoco.mj_step(model, data)
    x0 = data.qpos[qx]
    onset, slid_before = float("nan"), float("nan")
    tilt = start
    while tilt < limit + 3.0:
        tilt += rate_deg_s * dt
        _push(model, data, load_n, np.radians(tilt))
        mujoco.mj_step(model, data)
        slid = (data.qpos[qx] - x0) * 1e3
        if np.isnan(slid_before) and tilt >= limit - STICK_MARGIN_DEG:
            slid_before = slid
        if slid >= SLIP_ONSET_MM:
            onset = tilt
            break

    # Creep at 80 % of the limit.
    data = mujoco.MjData(model)
    hold = np.arctan(CREEP_LOAD_FRACTION * mu)
    for _ in range(int(SETTLE_S / dt)):
        _push(model, data, load_n, hold)
        mujoco.mj_step(model, data)
    x1 = data.qpos[qx]
    for _ in range(int(CREEP_TIME_S / dt)):
        _push(model, data, load_n, hold)
        mujoco.mj_step(model, data)
    creep = abs(data.qpos[qx] - x1) * 1e3
    return ContactCheck(
        settings=settings,
        friction=mu,
        limit_deg=float(limit),
        onset_deg=float(onset),
        slid_before_limit_mm=float(slid_before),
        creep_mm=float(creep),
    )


def check_candidates(friction: float | None = None) -> list[ContactCheck]:
    """:data:`CANDIDATES` and the scene's own setting (once)."""
    settings = list(CANDIDATES)
    if scene_contact_settings() not in settings:
        settings.append(scene_contact_settings())
    return [check_contact(s, friction) for s in settings]


def markdown_table(checks: list[ContactCheck]) -> str:
    scene = scene_contact_settings()
    rows = [
        "| setting | atan mu | slip onset | slid before atan mu - 0.5 | creep in 10 s at 80 % | passes |",
        "|---|---|---|---|---|---|",
    ]
    for c in checks:
        name = c.settings.label() + (" (the scene)" if c.settings == scene else "")
        onset = f"{c.onset_deg:.2f} deg" if np.isfinite(c.onset_deg) else "none"
        before = f"{c.slid_before_limit_mm:.3f} mm" if np.isfinite(c.slid_before_limit_mm) else "slid earlier"
        rows.append(
            f"| {name} | {c.limit_deg:.2f} deg | {onset} | {before} | "
            f"{c.creep_mm:.3f} mm | {'yes' if c.passes else 'no'} |"
        )
    return "\n".join(rows)


PROG = "python -m lerobot_dextac.sim.contact_check"


@dataclass
class ContactCheckConfig:
    """Stick, slip and creep of the pad on the thumb rest per MuJoCo contact setting."""

    # Pad-on-thumb-rest friction coefficient to test every setting at (default: the scene's THUMB_REST_FRICTION).
    friction: float | None = None
    # Also write the measured rows as JSON to this file.
    json: str | None = None

    def __post_init__(self) -> None:
        from lerobot_dextac.task_settings import check_friction

        if self.friction is not None:
            check_friction("--friction", self.friction)


def main(argv: list[str] | None = None) -> int:
    import json

    from lerobot_dextac.cli_args import parse_cli

    cfg = parse_cli(ContactCheckConfig, argv, PROG)
    checks = check_candidates(cfg.friction)
    print(markdown_table(checks))
    print(
        f"mujoco {mujoco.__version__}; load {PAD_LOAD_N} N, tilt {TILT_RATE_DEG_S} deg/s, slip onset at "
        f"{SLIP_ONSET_MM} mm, creep over {CREEP_TIME_S:g} s at {CREEP_LOAD_FRACTION:.0%} of the limit"
    )
    if cfg.json:
        with open(cfg.json, "w") as fh:
            json.dump([c.to_dict() for c in checks], fh, indent=1)
    return 0 if next(c for c in checks if c.settings == scene_contact_settings()).passes else 1


if __name__ == "__main__":
    raise SystemExit(main())


__all__ = [
    "CANDIDATES",
    "MUJOCO_DEFAULTS",
    "ContactCheck",
    "ContactCheckConfig",
    "ContactSettings",
    "check_candidates",
    "check_contact",
    "markdown_table",
    "scene_contact_settings",
]
