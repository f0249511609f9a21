"""``--suite=robustness``: how the trained networks hold up as the task moves away from the taught one.

Beyond the paper. The DexTac, w/o CoP and w/o Tactile networks of the ablation suite (the same stages, reused
by configuration hash) are evaluated with one thing changed at a time, against the nominal 30 mL task:

- the syringe's lateral offset (across the flange), its normal offset (towards the palm) and its roll about
  the barrel axis (``--env.pose_offset.*``), added to each seed's own draw within the pose range;
- the thumb rest's friction (``--env.press_friction``): other physics, so each of its points carries its own
  physics version;
- the syringe size (20 to 60 mL): the evals of Tables I-II themselves.

A point equal to the nominal task is the ablation's own eval. Every point of an axis uses the same seeds as the
nominal one (paired: the same syringes, moved), so a curve shows the perturbation, not a new draw.

Per point the report gives the success rate and the thumb-slip rate (episodes whose thumb pad left the plunger's
rest during the push, read from MuJoCo's contacts by the outcome monitor), each with its Wilson 95 % interval.
"""

from __future__ import annotations

from dataclasses import dataclass

from lerobot_dextac.experiments.stages import Stage
from lerobot_dextac.experiments.suite import (
    POLICIES,
    TRAIN_SIZES_ML,
    ZERO_SHOT_SIZE_ML,
    Ablation,
    Plan,
    eval_seeds,
    eval_stage,
)

NOMINAL_SIZE_ML = 30


@dataclass(frozen=True)
class Axis:
    """One perturbation: the env field it sets, its unit, its nominal value and the values of each scale."""

    key: str  # folder-safe name
    env_field: str  # --env.<env_field>=<value>; "syringe_ml": the size itself
    unit: str
    label: str
    values: dict[str, tuple[float, ...]]  # per scale


def _nominal_friction() -> float:
    from lerobot_dextac.sim.scene import THUMB_REST_FRICTION

    return float(THUMB_REST_FRICTION)


# The axes. Lateral as asked (0, +-3, +-6, +-10 mm: up to 10 of the 30 mL rest's 12 mm radius); normal
# +-3 and +-6 mm (twice the pose range's +-3 mm); roll +-8 and +-16 degrees (once and twice the range's +-8);
# friction 0.5 to 1.0 around the scene's 0.7; every size the simulation models. Smoke: the far end of each.
AXES: tuple[Axis, ...] = (
    Axis("lateral_mm", "pose_offset.lateral_mm", "mm", "syringe lateral offset (across the flange)",
         {"paper": (-10, -6, -3, 0, 3, 6, 10), "small": (-10, -6, 0, 6, 10), "smoke": (0, 10)}),
    Axis("normal_mm", "pose_offset.normal_mm", "mm", "syringe normal offset (towards the palm)",
         {"paper": (-6, -3, 0, 3, 6), "small": (-6, 0, 6), "smoke": (0, 6)}),
    Axis("roll_deg", "pose_offset.roll_deg", "deg", "syringe roll about its axis",
         {"paper": (-16, -8, 0, 8, 16), "small": (-16, 0, 16), "smoke": (0, 16)}),
    Axis("press_friction", "press_friction", "", "friction of the gel on the thumb rest",
         {"paper": (0.5, 0.6, 0.7, 0.8, 0.9, 1.0), "small": (0.5, 0.7, 1.0), "smoke": (0.5, 0.7)}),
    Axis("syringe_ml", "syringe_ml", "mL", "syringe size (20 mL unseen in training)",
         {"paper": (20, 30, 50, 60), "small": (20, 30, 50, 60), "smoke": (20, 30)}),
)


def nominal(axis: Axis) -> float:
    return {"syringe_ml": NOMINAL_SIZE_ML, "press_friction": _nominal_friction()}.get(axis.key, 0.0)


def _value_text(v: float) -> str:
    return f"{v:g}"


def robustness_stages(plan: Plan, ablation: Ablation) -> dict[tuple[str, str, float], Stage]:
    """(axis key, policy key, value) -> the eval stage of that point (the ablation's own at nominal points)."""
    points: dict[tuple[str, str, float], Stage] = {}
    for axis in AXES:
        for value in axis.values[plan.scale_name]:
            for policy in POLICIES:
                if axis.key == "syringe_ml":
                    size = int(value)
                    if size not in (*TRAIN_SIZES_ML, ZERO_SHOT_SIZE_ML):
                        raise ValueError(f"robustness size {size} mL has no Tables I-II eval")
                    points[(axis.key, policy.key, value)] = ablation.evals[(policy.key, size)]
                    continue
                if abs(value - nominal(axis)) < 1e-12:
                    points[(axis.key, policy.key, value)] = ablation.evals[(policy.key, NOMINAL_SIZE_ML)]
                    continue
                seeds = eval_seeds(NOMINAL_SIZE_ML, plan.scale.trials(NOMINAL_SIZE_ML))
                name = f"robust_{axis.key}_{_value_text(value)}_{policy.key}"
                points[(axis.key, policy.key, value)] = eval_stage(
                    plan, name, policy, ablation.trains[policy.network], NOMINAL_SIZE_ML, seeds,
                    env_args={axis.env_field: _value_text(value)},
                )
    return points


def _succeeded(record: dict) -> bool:
    return record["outcome"] == "success"


def thumb_slipped(record: dict) -> bool:
    """The thumb's pad left the plunger's rest during the push (the outcome monitor's lost contact; records from
    before ``lost_contact`` was written say so only in their reason)."""
    lost = record.get("lost_contact")
    if isinstance(lost, dict):
        return bool(lost.get("thumb"))
    return "thumb slipped" in str(record.get("reason", ""))


def robustness_table(axis: Axis, results, values) -> list[str]:
    """Rows = the axis's values; per policy its success and thumb-slip rates with Wilson 95 % intervals, and the
    physics version of the row's trials."""
    from lerobot_dextac.experiments.stats import rate_with_interval

    head = f"| {axis.key}" + (f" ({axis.unit})" if axis.unit else "") + " | physics | " + " | ".join(
        f"{p.label} success | {p.label} thumb slip" for p in POLICIES) + " |"
    lines = [head, "|---|---|" + "---|---|" * len(POLICIES)]
    for v in values:
        cells, versions = [], set()
        for p in POLICIES:
            if (axis.key, p.key, v) not in results:  # a run part way: this policy's eval has not finished
                cells += ["not run", "not run"]
                continue
            recs = results[(axis.key, p.key, v)]
            versions |= {r.get("physics_version", "") for r in recs}
            n = len(recs)
            for hit in (_succeeded, thumb_slipped):
                k = sum(hit(r) for r in recs)
                cells.append(f"{k}/{n}: {rate_with_interval(k, n)}")
        mark = " (nominal)" if abs(v - nominal(axis)) < 1e-12 else ""
        lines.append(f"| {_value_text(v)}{mark} | {', '.join(sorted(versions))} | " + " | ".join(cells) + " |")
    return lines


def robustness_figure(axis: Axis, results, values, fig_dir) -> str:
    """Success and thumb-slip rate against the axis, one line per policy, Wilson 95 % bars."""
    from lerobot_dextac.experiments.report import _matplotlib
    from lerobot_dextac.experiments.stats import wilson_interval

    _matplotlib()
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(1, 2, figsize=(10, 3.4))
    for k, p in enumerate(POLICIES):
        mine = [v for v in values if (axis.key, p.key, v) in results]  # a run part way: what has finished
        if not mine:
            continue
        for j, (what, hit) in enumerate((("success", _succeeded), ("thumb slip", thumb_slipped))):
            rates, lo, hi = [], [], []
            for v in mine:
                recs = results[(axis.key, p.key, v)]
                s, n = sum(hit(r) for r in recs), len(recs)
                a, b = wilson_interval(s, n)
                rates.append(100.0 * s / max(n, 1))
                lo.append(rates[-1] - 100 * a)
                hi.append(100 * b - rates[-1])
            x = np.asarray(mine, dtype=float) + (k - 1) * 0.01 * (max(values) - min(values) or 1)
            ax[j].errorbar(x, rates, yerr=[lo, hi], marker="o", capsize=3, label=p.label)
            ax[j].set_title(f"{what} % (Wilson 95 %)", fontsize=9)
            ax[j].set_xlabel(axis.label + (f" ({axis.unit})" if axis.unit else ""), fontsize=8)
            ax[j].set_ylim(-5, 105)
    ax[0].legend(fontsize=8)
    fig.tight_layout()
    fig_dir.mkdir(parents=True, exist_ok=True)
    name = f"fig_robust_{axis.key}.png"
    fig.savefig(fig_dir / name, dpi=110)
    plt.close(fig)
    return name


def robustness_section(out, plan: Plan, points, report_dir, done: set[str] | None = None) -> list[str]:
    """The report's robustness part: per axis its table and figure, of the values at least one policy's eval
    has finished (``done``: the finished stage names; None: all); the rest are named as not run yet."""
    from lerobot_dextac.experiments.report import one_physics, stage_results

    if done is not None:
        points = {k: st for k, st in points.items() if st.name in done}
    results = stage_results(out, points, lambda key: plan.scale.trials(int(key[2]) if key[0] == "syringe_ml"
                                                                        else NOMINAL_SIZE_ML))
    # Every axis but friction runs the nominal physics: one version among them, or the run mixes two.
    one_physics({k: v for k, v in results.items() if k[0] != "press_friction"}, "robustness (nominal physics)")
    lines = [
        "## Robustness (beyond the paper)",
        "",
        "The ablation suite's networks (reused by configuration hash), one thing changed at a time from the "
        f"nominal {NOMINAL_SIZE_ML} mL task; every point of an axis runs the nominal point's seeds (paired). Thumb "
        "slip: the thumb's pad left the plunger's rest during the push (MuJoCo's contacts, the outcome monitor). "
        "The friction rows are other physics and each has its own physics version; the others share the nominal one. "
        "The size axis is Tables I-II's own evals (their seeds per size).",
        "",
    ]
    for axis in AXES:
        planned = list(axis.values[plan.scale_name])
        values = [v for v in planned if any((axis.key, p.key, v) in results for p in POLICIES)]
        if not values:
            lines += [f"### {axis.label}", "", "Not run yet.", ""]
            continue
        waiting = [f"{p.label} at {', '.join(_value_text(v) for v in missing)}" for p in POLICIES
                   if (missing := [v for v in planned if (axis.key, p.key, v) not in results])]
        lines += [f"### {axis.label}", "", *robustness_table(axis, results, values), ""]
        lines += [f"Not run yet: {'; '.join(waiting)}.", ""] if waiting else []
        lines += [f"![{axis.key}]({robustness_figure(axis, results, values, report_dir)})", ""]
    return lines
