"""``--suite=tactile_only``: DexTac with and without its RGB camera (the paper's Table III and Fig. 7c).

- Experiment A, from the open hand: the ablation's DexTac network (reused) against ``dextac_act_no_rgb``
  trained on the same dataset (joints and the six tactile images, no fixed camera), both deployed with the
  force + CoP controller.
- Experiment B, the fingers already holding the syringe (``--env.start=grasped``): demonstrations recorded
  from that same start (as the paper's B implies), one dataset, and both networks trained on it.

The paper names no syringe for Table III; here every cell is the 30 mL syringe (the first training size) at
the Tables I-II evaluation seeds, so A and B see the same syringe poses. Demonstrations of B use their own
seeds (DEMO_SEED_BASE + 1000·S + 500 + k), disjoint from A's and from every evaluation seed.
"""

from __future__ import annotations

from lerobot_dextac.experiments.stages import Stage
from lerobot_dextac.experiments.suite import (
    NETWORK_CONFIGS,
    POLICIES,
    TRAIN_SIZES_ML,
    Ablation,
    Plan,
    PolicyRun,
    dataset_stage,
    demo_seeds,
    demo_stage,
    eval_seeds,
    eval_stage,
    train_stage,
)

SIZE_ML = 30
GRASPED_SEED_OFFSET = 500  # demonstrations of Experiment B: seeds after every open-start demonstration's
NO_RGB_CONFIG = "dextac_act_no_rgb.yaml"
DEXTAC = next(p for p in POLICIES if p.key == "dextac")
NO_RGB = PolicyRun("DexTac w/o RGB", "no_rgb", "no_rgb", "force_cop")
# The paper's Table III (F, P, S of 20 trials per condition).
PAPER_TABLE_III = {
    ("A", "DexTac"): (1, 2, 17),
    ("A", "DexTac w/o RGB"): (8, 2, 10),
    ("B", "DexTac"): (0, 2, 18),
    ("B", "DexTac w/o RGB"): (1, 2, 17),
}


def tactile_only_stages(plan: Plan, ablation: Ablation) -> tuple[list[Stage], dict[tuple[str, str], Stage]]:
    """(every stage of the suite in order, {(experiment, policy label): the eval stage})."""
    seeds = eval_seeds(SIZE_ML, plan.scale.trials(SIZE_ML))
    no_rgb_a = train_stage(plan, "train_no_rgb", NO_RGB_CONFIG, ablation.dataset)
    evals = {("A", DEXTAC.label): ablation.evals[(DEXTAC.key, SIZE_ML)],
             ("A", NO_RGB.label): eval_stage(plan, f"eval_no_rgb_{SIZE_ML}ml", NO_RGB, no_rgb_a, SIZE_ML, seeds)}
    n = plan.scale.demos_per_size
    demos = [demo_stage(plan, f"demos_{s}ml_grasped", s,
                        [x + GRASPED_SEED_OFFSET for x in demo_seeds(s, n)], start="grasped") for s in TRAIN_SIZES_ML]
    dataset = dataset_stage(plan, "dataset_grasped", [[d] for d in demos])
    trains = {p.label: train_stage(plan, f"train_{p.network}_grasped", cfg, dataset)
              for p, cfg in ((DEXTAC, NETWORK_CONFIGS["dextac"]), (NO_RGB, NO_RGB_CONFIG))}
    for p in (DEXTAC, NO_RGB):
        evals[("B", p.label)] = eval_stage(plan, f"eval_{p.key}_grasped_{SIZE_ML}ml", p, trains[p.label], SIZE_ML,
                                           seeds, env_args={"start": "grasped"})
    stages = [no_rgb_a, evals[("A", NO_RGB.label)], *demos, dataset, *trains.values(), evals[("B", DEXTAC.label)],
              evals[("B", NO_RGB.label)]]
    return stages, evals


def tactile_only_section(out, plan: Plan, evals, report_dir) -> list[str]:
    """Table III beside the paper's, and Fig. 7c."""
    from lerobot_dextac.experiments.report import _fps, _matplotlib, _rate, _rate_ci, one_physics, stage_results
    from lerobot_dextac.experiments.stats import wilson_interval

    res = stage_results(out, evals, lambda key: plan.scale.trials(SIZE_ML))
    physics = one_physics(res, "tactile-only")
    lines = [
        "## Table III: purely tactile (with and without the RGB camera)",
        "",
        f"{SIZE_ML} mL, force + CoP controller; A: open hand, B: fingers already in contact (`--env.start=grasped`, "
        f"networks trained on demonstrations from that start). Physics `{physics}`.",
        "",
        "| Condition | Fail | Partial | Success | Success [Wilson 95 %] | Paper F / P / S |",
        "|---|---|---|---|---|---|",
    ]
    visuals = (("With visual", DEXTAC.label), ("Without visual", NO_RGB.label))
    cells = {key: _fps(recs) for key, recs in res.items()}  # (experiment, policy label) -> F, P, S
    for (exp, label), (f, p, k) in cells.items():
        visual = next(v for v, lb in visuals if lb == label)
        lines.append(f"| {visual} ({exp}) | {f} | {p} | {k} | {_rate_ci([(f, p, k)])} | "
                     f"{' / '.join(map(str, PAPER_TABLE_III[(exp, label)]))} |")
    _matplotlib()
    import matplotlib.pyplot as plt
    import numpy as np

    fig, ax = plt.subplots(figsize=(5.5, 3.4))
    x = np.arange(2)
    for k, (visual, label) in enumerate(visuals):
        at = x + (k - 0.5) * 0.38
        ours = [cells.get((e, label), (0, 0, 0)) for e in ("A", "B")]
        rate = [_rate([c]) for c in ours]
        band = [wilson_interval(c[2], sum(c)) for c in ours]
        err = [[r - 100 * lo for r, (lo, _) in zip(rate, band, strict=True)],
               [100 * hi - r for r, (_, hi) in zip(rate, band, strict=True)]]
        ax.bar(at, rate, 0.38, yerr=err, capsize=3, label=visual)
        paper = [_rate([PAPER_TABLE_III[(e, label)]]) for e in ("A", "B")]
        ax.plot(at, paper, "D", color="crimson", markeredgecolor="white", linestyle="none", markersize=7,
                label="paper (real hand)" if k == 0 else None)
    ax.set_xticks(x, ["Experiment A (open hand)", "Experiment B (grasped)"], fontsize=8)
    ax.set_ylabel("success % (Wilson 95 %)")
    ax.set_ylim(0, 125)  # room above 100 % for the legend, clear of the bars
    ax.set_yticks(range(0, 101, 20))
    ax.legend(fontsize=8, loc="upper center", ncol=3)
    ax.set_title("(c) input and experimental condition", fontsize=9)
    fig.tight_layout()
    report_dir.mkdir(parents=True, exist_ok=True)
    fig.savefig(report_dir / "fig7c_tactile_only.png", dpi=110)
    plt.close(fig)
    return lines + ["", "![tactile only](fig7c_tactile_only.png)", ""]
