"""``lerobot-dextac-check``: the paper's tactile ablation on the simulated hand, without learning.

Per syringe size and seed k (``--first_seed``, ``--seeds``), every replay runs at the syringe pose of
seed k drawn from the env's own distribution (``sample_pose``, as ``lerobot-eval --seed=k`` does); the
demonstration it replays was taught at an independent pose of that distribution (seed k + 10**6):

(a) the scripted teacher's demonstration (hand-by-hand teaching, servos off), at its own pose;
(b) replay of its joints with plain position control;
(c) replay of joints + recorded force through eq. (9) (push along the fingertip axis, as the paper);
(d) as (c) plus the CoP correction of eq. (10): (c) and (d) differ in eq. (10) alone;
(e) as (d) with the eq. (9) push along the gel's contact normal (an option, its own row).

(c)-(e) run through the Pinocchio tactile controller. Prints the F/P/S table per size and mode, and the
mean plunger fraction. ``--sweep=NAME=V1,V2,...`` repeats the whole check per value of one physical
parameter (see ``SWEEPS``) and prints one table per value.
"""

from __future__ import annotations

import json
import sys
from collections import Counter
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from lerobot_dextac.scripts._args import SizeSeedArgs, parse_cli

MODES = {"a": "teacher", "b": "position", "c": "force", "d": "force_cop", "e": "force_cop normal push"}
DEMO_SEED_OFFSET = 10**6  # the demonstration of check seed k is taught at the pose of seed k + this


@dataclass(frozen=True)
class Sweep:
    """One physical parameter the check can vary: where it acts, its physical range, its unit."""

    # "sim": a SimConfig field; "servo": a ServoSettings field; "tracking": a MarkerTrackingSettings
    # field; "servo_kp": the servo gain, with the controller's K scaled alike; "controller": a
    # TactileControllerConfig field; "offset": replay pose.
    target: str
    field: str
    lo: float
    hi: float
    unit: str
    why: str


SWEEPS: dict[str, Sweep] = {
    "rest_friction": Sweep("sim", "thumb_rest_friction", 0.2, 1.5, "", "silicone gel on the thumb rest (PP)"),
    "offset_lateral_mm": Sweep("offset", "lateral", -10.0, 10.0, "mm", "replay pose moved across the flange"),
    "offset_normal_mm": Sweep("offset", "normal", -10.0, 10.0, "mm", "replay pose moved off the hand's plane"),
    "servo_kp_scale": Sweep(
        "servo_kp", "servo_kp_scale", 0.5, 1.5, "x", "servo stiffness (the controller's K follows)"
    ),
    "goal_current_ma": Sweep("servo", "goal_current_ma", 50.0, 800.0, "mA", "XL330 goal current: the torque ceiling"),
    "controller_k_scale": Sweep("controller", "joint_kp_scale", 0.5, 1.5, "x", "controller's K against the servo's"),
    "axis_tilt_deg": Sweep("sim", "axis_tilt_deg", 10.0, 40.0, "deg", "syringe axis below the fingers"),
    "marker_noise_mm": Sweep("tracking", "position_noise_mm", 0.0, 0.5, "mm", "tracked marker position noise (std)"),
    "marker_dropout": Sweep("tracking", "contact_dropout", 0.0, 0.9, "", "share of contact-area markers lost"),
    "latency_frames": Sweep("tracking", "latency_frames", 0.0, 5.0, "frames", "tactile reading delay (1/30 s)"),
}
INTEGER_SWEEPS = {"latency_frames"}


def parse_sweep(text: str) -> tuple[str, list[float]]:
    """``NAME=V1,V2,...`` -> (name, values); a clear error for an unknown name or a value out of range."""
    name, sep, values = text.partition("=")
    if name not in SWEEPS:
        raise ValueError(f"unknown sweep parameter {name!r} in --sweep; allowed: {', '.join(SWEEPS)}")
    sweep = SWEEPS[name]
    try:
        vals = [float(v) for v in values.split(",") if v.strip()] if sep else []
    except ValueError:
        raise ValueError(f"--sweep={name}=...: values must be numbers separated by commas, got {values!r}") from None
    if not vals:
        raise ValueError(f"--sweep={name} needs values: {name}=V1,V2,... in [{sweep.lo}, {sweep.hi}] {sweep.unit}")
    bad = [
        v
        for v in vals
        if not (np.isfinite(v) and sweep.lo <= v <= sweep.hi) or (name in INTEGER_SWEEPS and v != int(v))
    ]
    if bad:
        kind = "integers in" if name in INTEGER_SWEEPS else "its physical range"
        raise ValueError(f"--sweep={name}: {bad} outside {kind} [{sweep.lo}, {sweep.hi}] {sweep.unit} ({sweep.why})")
    return name, vals


def sweep_overrides(sweep: Sweep, value: float) -> tuple[dict, dict, tuple[str, float] | None]:
    """(SimConfig overrides, TactileControllerConfig overrides, replay offset) of one sweep value."""
    from lerobot_dextac.servo import ServoSettings
    from lerobot_dextac.sim.marker_tracking import MarkerTrackingSettings

    if sweep.target == "sim":
        return {sweep.field: value}, {}, None
    if sweep.target == "servo":
        return {"servo": ServoSettings(**{sweep.field: int(round(value))})}, {}, None
    if sweep.target == "tracking":
        v = int(value) if sweep.field == "latency_frames" else value
        return {"tracking": MarkerTrackingSettings(**{sweep.field: v})}, {}, None
    if sweep.target == "servo_kp":
        return {"servo_kp_scale": value}, {"joint_kp_scale": value}, None
    if sweep.target == "controller":
        return {}, {sweep.field: value}, None
    return {}, {}, (sweep.field, value / 1000.0)


def replay_config(size_ml: int, seed: int, sim_overrides: dict, offset: tuple[str, float] | None):
    """SimConfig of check seed ``seed``'s replays: the env's pose of that seed, plus an optional extra
    offset (axis 'lateral' or 'normal' of the syringe frame, metres) and physics overrides."""
    from lerobot_dextac.sim.syringe import sample_pose, syringe_spec
    from lerobot_dextac.sim.world import SimConfig

    cfg = SimConfig(syringe_ml=size_ml, seed=seed, render_images=False, **sim_overrides)
    if offset is not None and offset[1] != 0.0:
        column = {"lateral": 0, "normal": 1}[offset[0]]
        rotation = sample_pose(
            syringe_spec(size_ml), seed, axis_tilt_rad=np.radians(cfg.axis_tilt_deg), pose_range=cfg.pose_range
        ).rotation
        cfg.extra_syringe_offset_m = tuple(float(v) for v in offset[1] * rotation[:, column])
    return cfg


def check_one(
    size_ml: int,
    seed: int,
    sim_overrides: dict | None = None,
    controller_overrides: dict | None = None,
    offset: tuple[str, float] | None = None,
) -> dict:
    """Rows (a)-(e) of one size and seed: each row's outcome record."""
    from lerobot_dextac.controller.config_tactile_controller import TactileControllerConfig
    from lerobot_dextac.rollouts.episodes import replay_episode, run_teacher_episode
    from lerobot_dextac.sim.world import SimConfig

    sim_overrides, controller_overrides = sim_overrides or {}, controller_overrides or {}
    taught = SimConfig(syringe_ml=size_ml, seed=seed + DEMO_SEED_OFFSET, render_images=False, **sim_overrides)
    demo = run_teacher_episode(taught)
    replay = replay_config(size_ml, seed, sim_overrides, offset)
    out = {"size_ml": size_ml, "seed": seed, "demo_seed": taught.seed, "a": demo.outcome.to_dict()}
    for key, mode, direction in (
        ("b", "position", "sensor_z"),
        ("c", "force", "sensor_z"),
        ("d", "force_cop", "sensor_z"),
        ("e", "force_cop", "contact_normal"),
    ):
        ctrl = TactileControllerConfig(mode=mode, cop_force_direction=direction, **controller_overrides)
        out[key] = replay_episode(replay, demo.actions, mode, ctrl).outcome.to_dict()
    return out


def _table(results: list[dict], sizes: list[int]) -> str:
    from lerobot_dextac.scripts.tables import fps_table, label_width

    rows = [
        (f"({key}) {name}", {s: Counter(r[key]["outcome"] for r in results if r["size_ml"] == s) for s in sizes})
        for key, name in MODES.items()
    ]
    table = fps_table(rows, sizes)
    width = label_width([label for label, _ in rows], "mode")
    lines = [f"{'mean plunger fraction':<{width}}" + "".join(f"{f'{s} mL':>16}" for s in sizes)]
    for key, name in MODES.items():
        fracs = [np.mean([r[key]["plunger_fraction"] for r in results if r["size_ml"] == s]) for s in sizes]
        lines.append(f"{f'({key}) {name}':<{width}}" + "".join(f"{f:>16.3f}" for f in fracs))
    return table + "\n\n" + "\n".join(lines)


def _job(args: tuple) -> dict:
    return check_one(*args)


def run_check(sizes, seeds, sim_overrides=None, controller_overrides=None, offset=None, workers: int = 2) -> list[dict]:
    jobs = [(s, seed, sim_overrides, controller_overrides, offset) for s in sizes for seed in seeds]
    from tqdm import tqdm

    with ProcessPoolExecutor(max_workers=max(1, workers)) as ex:
        return list(tqdm(ex.map(_job, jobs), total=len(jobs), desc="check episodes", unit="seed"))


@dataclass
class CheckConfig(SizeSeedArgs):
    """The paper's tactile ablation without learning: teacher demo (a) and its replays (b)-(e) per mode."""

    # Number of seeds per size, 1 to 10000 (each seed: one teacher demo and four replays).
    seeds: int = 20
    # First seed: tune on seeds below 1000, report on seeds 1000 and up (the demo of seed k is taught at k + 10**6).
    first_seed: int = 0
    # Also write every episode's outcome record (every sweep value's) to this JSON file.
    json: str | None = None
    # NAME=V1,V2,... in NAME's unit: one table per value of a physical parameter (SWEEPS; a bad NAME lists all).
    sweep: str | None = None
    # Ideal BioTip readout: no marker noise, lost markers or latency (the tracking is turned off).
    ideal_sensing: bool = False
    # The controller's joint stiffness K from the simulated servo gain itself, not the estimated K.
    exact_stiffness: bool = False

    def __post_init__(self) -> None:
        super().__post_init__()
        if not 1 <= self.seeds <= 10_000:
            raise ValueError(f"--seeds must be in [1, 10000], got {self.seeds}")
        top = 2**31 - DEMO_SEED_OFFSET - self.seeds  # the demo seeds k + 10**6 stay below 2**31
        if not 0 <= self.first_seed < top:
            raise ValueError(f"--first_seed must be in [0, {top}) with --seeds={self.seeds}, got {self.first_seed}")
        if self.sweep is not None:
            name, _ = parse_sweep(self.sweep)
            if self.ideal_sensing and SWEEPS[name].target == "tracking":
                raise ValueError(
                    f"--sweep={self.sweep} varies the marker tracking that --ideal_sensing=true turns off; "
                    "drop one of them"
                )


def main(argv: list[str] | None = None) -> int:
    args = parse_cli(CheckConfig, argv, "lerobot-dextac-check")
    sweep = parse_sweep(args.sweep) if args.sweep is not None else None
    seeds = list(range(args.first_seed, args.first_seed + args.seeds))
    base_sim, base_ctrl = {}, {}
    if args.ideal_sensing:
        from lerobot_dextac.sim.marker_tracking import MarkerTrackingSettings

        base_sim["tracking"] = MarkerTrackingSettings(enabled=False)
    if args.exact_stiffness:
        base_ctrl["finger_kp_scale"] = None
    settings = [(None, {}, {}, None)]
    if sweep is not None:
        name, values = sweep
        s = SWEEPS[name]
        settings = [(v, *sweep_overrides(s, v)) for v in values]
    report = []
    for value, sim_o, ctrl_o, offset in settings:
        results = run_check(args.sizes, seeds, {**base_sim, **sim_o}, {**base_ctrl, **ctrl_o}, offset, args.workers)
        versions = sorted({r[k]["physics_version"] for r in results for k in MODES})
        physics = f"physics {', '.join(versions)}"  # a sweep point's physics is its own
        if sweep is not None:
            print(f"\n== {sweep[0]} = {value:g} {SWEEPS[sweep[0]].unit} (seeds {seeds[0]}-{seeds[-1]}, {physics}) ==")
        else:
            print(f"seeds {seeds[0]}-{seeds[-1]}, {physics}")
        print(_table(results, args.sizes))
        report.append(
            {
                "sweep": None if sweep is None else sweep[0],
                "value": value,
                "ideal_sensing": args.ideal_sensing,
                "exact_stiffness": args.exact_stiffness,
                "episodes": results,
            }
        )
    if args.json:
        with open(args.json, "w") as fh:
            json.dump({"seeds": seeds, "runs": report}, fh, indent=1)
    return 0


if __name__ == "__main__":
    sys.exit(main())
