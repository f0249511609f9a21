"""``--suite=data_efficiency``: DexTac against the number of demonstrations (the paper's Fig. 8).

The paper records 50 demonstrations per size and trains on nested subsets of 10, 20, 30, 40 and 50 per size
("increasing performance with increasing data amounts, but reach[es] a plateau at 30 demonstrations"). Here the
training sizes are the ablation's (30, 50, 60 mL; 20 mL stays unseen and is evaluated zero-shot): the first
``demos_per_size`` demonstrations of each size are the ablation's own stage, the rest a second stage of the
next seeds, so every subset is a prefix of the next. Each subset gets its own training dataset and DexTac
network, identical otherwise; the subset equal to the ablation's count is the ablation's dataset, network and
evals, reused by configuration hash. Every network is evaluated on every size with the Tables I-II seeds.
"""

from __future__ import annotations

from lerobot_dextac.experiments.stages import Stage
from lerobot_dextac.experiments.suite import (
    NETWORK_CONFIGS,
    POLICIES,
    TRAIN_SIZES_ML,
    Ablation,
    Plan,
    dataset_stage,
    demo_seeds,
    demo_stage,
    eval_seeds,
    eval_sizes,
    eval_stage,
    train_stage,
)

# Demonstrations per size of each network, per scale; the ablation's own count must be one of them.
SUBSETS: dict[str, tuple[int, ...]] = {"paper": (10, 20, 30, 40, 50), "small": (2, 4, 6, 10), "smoke": (1, 2)}
DEXTAC = next(p for p in POLICIES if p.key == "dextac")


def data_efficiency_stages(plan: Plan, ablation: Ablation) -> tuple[list[Stage], dict[tuple[int, int], Stage]]:
    """(every stage of the suite in order, {(demos per size, size): the eval stage})."""
    subsets = SUBSETS[plan.scale_name]
    have = plan.scale.demos_per_size
    if have not in subsets:
        raise ValueError(f"data-efficiency subsets {subsets} of scale {plan.scale_name!r} must include the "
                         f"ablation's {have} demonstrations per size")
    stages: list[Stage] = []
    more: dict[int, Stage] = {}
    if max(subsets) > have:
        for size in TRAIN_SIZES_ML:
            seeds = demo_seeds(size, max(subsets))[have:]  # the next seeds after the ablation's
            more[size] = demo_stage(plan, f"demos_{size}ml_more", size, seeds)
            stages.append(more[size])
    evals: dict[tuple[int, int], Stage] = {}
    for n in subsets:
        if n == have:
            for size in eval_sizes("all"):
                evals[(n, size)] = ablation.evals[(DEXTAC.key, size)]
            continue
        groups = [[demos] + ([more[size]] if n > have else []) for demos, size in zip(ablation.demos, TRAIN_SIZES_ML,
                                                                                         strict=True)]
        dataset = dataset_stage(plan, f"dataset_n{n}", groups, per_group=n)
        train = train_stage(plan, f"train_dextac_n{n}", NETWORK_CONFIGS["dextac"], dataset)
        stages += [dataset, train]
        for size in eval_sizes("all"):
            evals[(n, size)] = eval_stage(plan, f"eval_dextac_n{n}_{size}ml", DEXTAC, train, size,
                                          eval_seeds(size, plan.scale.trials(size)))
            stages.append(evals[(n, size)])
    return stages, evals


def data_efficiency_section(out, plan: Plan, evals, report_dir) -> list[str]:
    """The table (success per subset and size, Wilson 95 %) and Fig. 8 (one curve per size with its band)."""
    from lerobot_dextac.experiments.report import _fps, _matplotlib, _rate, _rate_ci, one_physics, stage_results
    from lerobot_dextac.experiments.stats import wilson_interval
    from lerobot_dextac.experiments.suite import ZERO_SHOT_SIZE_ML

    subsets = SUBSETS[plan.scale_name]
    sizes = eval_sizes("all")
    res = stage_results(out, evals, lambda key: plan.scale.trials(key[1]))
    physics = one_physics(res, "data-efficiency")
    lines = [
        "## Data efficiency (the paper's Fig. 8)",
        "",
        f"DexTac trained on the first N demonstrations of each of {', '.join(map(str, TRAIN_SIZES_ML))} mL "
        f"(nested subsets; N = {plan.scale.demos_per_size} is the ablation's network), {ZERO_SHOT_SIZE_ML} mL unseen. "
        f"Physics `{physics}`. Success [Wilson 95 %]:",
        "",
        "| demos per size | " + " | ".join(f"{s} mL" for s in sizes) + " | all sizes |",
        "|---|" + "---|" * (len(sizes) + 1),
    ]
    cells = {key: _fps(recs) for key, recs in res.items()}  # (demos per size, size) -> F, P, S

    def cell(fps: list[tuple[int, int, int]]) -> str:  # "successes/trials: rate [interval]"
        return f"{sum(c[2] for c in fps)}/{sum(map(sum, fps))}: {_rate_ci(fps)}"

    for n in subsets:
        row = [cells[(n, s)] for s in sizes]
        lines.append(f"| {n} | " + " | ".join(cell([c]) for c in row) + f" | {cell(row)} |")
    _matplotlib()
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(5.5, 3.6))
    for s in sizes:
        curve = [cells[(n, s)] for n in subsets]
        band = [wilson_interval(c[2], sum(c)) for c in curve]
        ax.plot(subsets, [_rate([c]) for c in curve], marker="o",
                label=f"{s} mL" + (" (unseen)" if s == ZERO_SHOT_SIZE_ML else ""))
        ax.fill_between(subsets, [100 * lo for lo, _ in band], [100 * hi for _, hi in band], alpha=0.15)
    ax.set_xlabel("demonstrations per training size")
    ax.set_ylabel("success % (Wilson 95 % band)")
    ax.set_ylim(-5, 105)
    ax.legend(fontsize=8)
    fig.tight_layout()
    report_dir.mkdir(parents=True, exist_ok=True)
    fig.savefig(report_dir / "fig8_data_efficiency.png", dpi=110)
    plt.close(fig)
    return lines + ["", "![data efficiency](fig8_data_efficiency.png)", ""]
