"""``--suite=training_seeds``: each network of Tables I-II trained again with a second seed.

Same dataset, same configuration, ``lerobot-train --seed`` changed (weight initialisation, batch order,
dropout); evaluated on the same seeds. The report gives each policy's success per training seed and the
spread between the two: how much of a gap between policies one training run can make on its own.
"""

from __future__ import annotations

from lerobot_dextac.experiments.stages import Stage
from lerobot_dextac.experiments.suite import (
    NETWORK_CONFIGS,
    POLICIES,
    TRAIN_SEED,
    Ablation,
    Plan,
    eval_seeds,
    eval_sizes,
    eval_stage,
    train_stage,
)

SECOND_SEED = TRAIN_SEED + 1


def training_seed_stages(plan: Plan, ablation: Ablation) -> tuple[list[Stage], dict[tuple[int, str, int], Stage]]:
    """(every stage of the suite in order, {(training seed, policy key, size): the eval stage}) with the
    first seed's entries the ablation's own."""
    trains = {network: train_stage(plan, f"train_{network}_seed{SECOND_SEED}", yaml, ablation.dataset, SECOND_SEED)
              for network, yaml in NETWORK_CONFIGS.items()}
    stages: list[Stage] = list(trains.values())
    evals: dict[tuple[int, str, int], Stage] = {}
    for policy in POLICIES:
        for size in eval_sizes("all"):
            evals[(TRAIN_SEED, policy.key, size)] = ablation.evals[(policy.key, size)]
            st = eval_stage(plan, f"eval_{policy.key}_{size}ml_seed{SECOND_SEED}", policy, trains[policy.network], size,
                            eval_seeds(size, plan.scale.trials(size)))
            evals[(SECOND_SEED, policy.key, size)] = st
            stages.append(st)
    return stages, evals


def training_seeds_section(out, plan: Plan, evals) -> list[str]:
    """Success per policy, size and training seed, and the spread between the seeds."""
    from lerobot_dextac.experiments.report import one_physics, stage_results
    from lerobot_dextac.experiments.stats import rate_with_interval

    sizes = eval_sizes("all")
    res = stage_results(out, evals, lambda key: plan.scale.trials(key[2]))
    physics = one_physics(res, "training-seed")
    lines = [
        "## Two training seeds",
        "",
        f"Each network trained with `--seed={TRAIN_SEED}` and `--seed={SECOND_SEED}` on the same dataset, evaluated "
        f"on the same seeds; physics `{physics}`. Successes per size, then the rate over all sizes [Wilson 95 %]; "
        "spread = the difference between the two seeds' rates, in points.",
        "",
        "| Policy | training seed | " + " | ".join(f"{s} mL" for s in sizes) + " | all sizes | spread |",
        "|---|---|" + "---|" * (len(sizes) + 2),
    ]
    for p in POLICIES:
        rates = []
        for seed in (TRAIN_SEED, SECOND_SEED):
            ks = [sum(r["outcome"] == "success" for r in res[(seed, p.key, s)]) for s in sizes]
            ns = [len(res[(seed, p.key, s)]) for s in sizes]
            rates.append(100.0 * sum(ks) / max(sum(ns), 1))
            spread = f"{abs(rates[1] - rates[0]):.1f}" if len(rates) == 2 else ""
            lines.append(f"| {p.label} | {seed} | " + " | ".join(f"{k}/{n}" for k, n in zip(ks, ns, strict=True))
                         + f" | {rate_with_interval(sum(ks), sum(ns))} | {spread} |")
    return lines + [""]
