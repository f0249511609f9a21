"""``report.md`` of an experiments run: Tables I and II beside the paper's, Figs. 5-7 as PNG, wall times.

Everything comes from the eval stages' outcome records (the env writes one per episode, with the
thumb's per-step force and CoP errors and the controller's commands) and the stage records.
"""

from __future__ import annotations

import json
import platform
import re
from collections import Counter
from pathlib import Path

from lerobot_dextac.experiments.stats import rate_with_interval, two_proportion_p_value
from lerobot_dextac.experiments.suite import POLICIES, TRAIN_SIZES_ML, ZERO_SHOT_SIZE_ML, read_outcomes

# The paper's Table I (F, P, S of 20 trials per size) and Table II (20 mL, zero-shot).
PAPER_TABLE_I = {
    "w/o Tactile": {30: (19, 1, 0), 50: (20, 0, 0), 60: (20, 0, 0)},
    "w/o CoP": {30: (2, 14, 4), 50: (3, 3, 14), 60: (0, 2, 18)},
    "DexTac": {30: (1, 2, 17), 50: (2, 0, 18), 60: (0, 0, 20)},
}
PAPER_TABLE_II = {"w/o Tactile": (20, 0, 0), "w/o CoP": (7, 12, 1), "DexTac": (5, 2, 13)}
FIGURES = ("fig7_success.png", "fig6_thumb_errors.png", "fig5_tactile_command.png")
TRAINING_FIGURE = "training_loss.png"
LOSS_TERMS = ("loss", "l1_delta_q", "l1_force", "l1_cop", "kld_loss")
_PLAIN_STEP = re.compile(r"step:(\d+)(?![\d.KMB])")
_BAR_STEP = re.compile(r"(\d+)/(\d+) \[[^\]]*\]$")  # tqdm's counter printed right before the log line
_CFG_STEPS = re.compile(r"cfg\.steps=(\d+)")  # each lerobot-train start logs its total steps


def _matplotlib():
    """matplotlib on its file backend, or an ImportError naming the experiments extra."""
    from lerobot_dextac.extras import require

    matplotlib = require("matplotlib", "experiments", "the experiments report's figures")
    matplotlib.use("Agg")
    return matplotlib


def learning_curves(out: Path, stages: list[str] | None = None) -> dict[str, dict[str, list[tuple[int, float]]]]:
    """network -> loss term -> [(step, value)], parsed from lerobot-train's log lines in train_*/log.txt (only
    the train stages named in ``stages``, when given).

    lerobot-train prints the step rounded from 1000 on ("step:1K"); the exact step is then read from the
    progress bar's counter that precedes the log line. A run resumed from a checkpoint appends to the same log,
    and its bar counts from 0 to the steps left (cfg.steps minus the checkpoint's step), so its counter is
    shifted by the steps already done."""
    curves: dict[str, dict[str, list[tuple[int, float]]]] = {}
    for log in sorted(Path(out).glob("train_*/log.txt")):
        if stages is not None and log.parent.name not in stages:
            continue
        terms: dict[str, dict[int, float]] = {}
        total_steps = None  # the latest start's cfg.steps
        for raw in log.read_text(errors="replace").split("\n"):
            for chunk in raw.split("\r"):
                at = chunk.find("INFO")
                line = chunk[at:] if at >= 0 else chunk
                if cfg := _CFG_STEPS.search(line):
                    total_steps = int(cfg.group(1))
                if " loss:" not in line:
                    continue
                plain = _PLAIN_STEP.search(line)
                bar = _BAR_STEP.search(chunk[:at].rstrip()) if at > 0 else None
                if bar:
                    done_before = total_steps - int(bar.group(2)) if total_steps else 0
                    step = int(bar.group(1)) + max(done_before, 0)
                elif plain:
                    step = int(plain.group(1))
                else:
                    continue  # a rounded step without a counter: unknown
                for term in LOSS_TERMS:
                    m = re.search(rf"\b{term}:([-+0-9.eE]+)", line)
                    if m:
                        terms.setdefault(term, {})[step] = float(m.group(1))  # a resumed run overwrites
        if terms:
            curves[log.parent.name.removeprefix("train_")] = {t: sorted(v.items()) for t, v in terms.items()}
    return curves


def _logged_terms(curves) -> list[str]:
    """The loss terms any network logged, in LOSS_TERMS order."""
    return [t for t in LOSS_TERMS if any(t in c for c in curves.values())]


def training_figure(curves, fig_dir: Path) -> str | None:
    """Loss terms over training steps per network (log scale); None without logged steps."""
    if not curves:
        return None
    _matplotlib()
    import matplotlib.pyplot as plt

    terms = _logged_terms(curves)
    fig, ax = plt.subplots(1, len(terms), figsize=(3.2 * len(terms), 3.0), squeeze=False)
    for k, term in enumerate(terms):
        for network, c in curves.items():
            if term in c:
                steps, values = zip(*c[term], strict=True)
                ax[0][k].plot(steps, values, marker=".", label=network)
        ax[0][k].set_yscale("log")
        ax[0][k].set_title(term)
        ax[0][k].set_xlabel("training step")
    ax[0][0].legend(fontsize=8)
    fig.tight_layout()
    fig_dir.mkdir(parents=True, exist_ok=True)
    fig.savefig(fig_dir / TRAINING_FIGURE, dpi=110)
    plt.close(fig)
    return TRAINING_FIGURE


def curve_table(curves) -> list[str]:
    """First and last logged value of each loss term per network."""
    terms = _logged_terms(curves)
    lines = ["| network | steps logged | " + " | ".join(f"{t} first -> last" for t in terms) + " |",
             "|---|---|" + "---|" * len(terms)]
    for network, c in curves.items():
        cells = [f"{c[t][0][1]:.3f} -> {c[t][-1][1]:.3f}" if t in c else "" for t in terms]
        lines.append(f"| {network} | {c[terms[0]][0][0]}-{c[terms[0]][-1][0]} | " + " | ".join(cells) + " |")
    return lines


def _suite_sections(sp, report_dir: Path, done: set[str]) -> list[str]:
    """The sections of the suites beyond Tables I-II that this run holds; a section whose evals have not all
    finished says how many have (robustness shows the points that have)."""
    from lerobot_dextac.experiments.data_efficiency import data_efficiency_section
    from lerobot_dextac.experiments.robustness import robustness_section
    from lerobot_dextac.experiments.tactile_only import tactile_only_section
    from lerobot_dextac.experiments.training_seeds import training_seeds_section

    out, plan = sp.plan.out, sp.plan
    lines: list[str] = []
    for title, evals, section in (
        ("Two training seeds", sp.training_seeds, lambda: training_seeds_section(out, plan, sp.training_seeds)),
        ("Robustness", sp.robustness, lambda: robustness_section(out, plan, sp.robustness, report_dir, done)),
        ("Data efficiency", sp.data_efficiency,
         lambda: data_efficiency_section(out, plan, sp.data_efficiency, report_dir)),
        ("Table III", sp.tactile_only, lambda: tactile_only_section(out, plan, sp.tactile_only, report_dir)),
    ):
        if not evals:
            continue
        finished = sum(st.name in done for st in evals.values())
        if finished == len(evals) or (title == "Robustness" and finished):
            lines += section()
        else:
            lines += [f"## {title}", "", f"{finished} of {len(evals)} eval stages have finished; the section waits "
                      "for all of them.", ""]
    return lines


def _fps(records: list[dict]) -> tuple[int, int, int]:
    c = Counter(r["outcome"] for r in records)
    return c["failure"], c["partial"], c["success"]


def _rate(cells: list[tuple[int, int, int]]) -> float:
    n = sum(sum(c) for c in cells)
    return 100.0 * sum(c[2] for c in cells) / max(n, 1)


def _rate_ci(cells: list[tuple[int, int, int]]) -> str:
    """Success rate of F/P/S cells with its Wilson 95 % interval."""
    return rate_with_interval(sum(c[2] for c in cells), sum(sum(c) for c in cells))


def stage_results(out: Path, evals: dict, trials) -> dict:
    """key -> the outcome records of the lowest seeds of ``evals[key]``'s stage; ``trials(key)``: how many (an eval may
    run surplus episodes in its last batch)."""
    return {key: sorted(read_outcomes(out / st.name), key=lambda r: r["seed"])[: trials(key)]
            for key, st in evals.items()}


def one_physics(res: dict, what: str) -> str:
    """The one physics version of ``res`` (key -> records); results of two never share a table (ValueError)."""
    versions = sorted({r.get("physics_version", "") for recs in res.values() for r in recs})
    if len(versions) > 1:
        raise ValueError(f"{what} trials ran on {len(versions)} physics versions {versions}: results of different "
                         "physics never share a table; rerun the stages of the older ones")
    return versions[0] if versions else ""


def require_one_physics(results) -> str:
    """The one physics version of Tables I-II's records (policy label -> size -> records)."""
    return one_physics({(label, size): recs for label, per_size in results.items() for size, recs in per_size.items()},
                       "these")


def cop_significance(results, sizes) -> str:
    """DexTac against w/o CoP over ``sizes``: both successes and the two-proportion test's p-value."""
    k, n = {}, {}
    for label in ("DexTac", "w/o CoP"):
        cells = [_fps(results[label][s]) for s in sizes]
        k[label], n[label] = sum(c[2] for c in cells), sum(sum(c) for c in cells)
    if not (n["DexTac"] and n["w/o CoP"]):
        return ""
    p = two_proportion_p_value(k["DexTac"], n["DexTac"], k["w/o CoP"], n["w/o CoP"])
    return (f"DexTac {k['DexTac']}/{n['DexTac']} against w/o CoP {k['w/o CoP']}/{n['w/o CoP']} "
            f"({', '.join(f'{s} mL' for s in sizes)}): two-sided two-proportion z-test p = {p:.3g}"
            f"{' (significant at 0.05)' if p < 0.05 else ' (not significant at 0.05)'}.")


def table_i(results, sizes) -> list[str]:
    head = "| Policy | " + " | ".join(f"{s} mL F / P / S" for s in sizes) + " | Success [Wilson 95 %] | Paper: " + \
        " | ".join(f"{s} mL" for s in sizes) + " | Paper % |"
    lines = [head, "|" + "---|" * (3 + 2 * len(sizes))]
    for p in POLICIES:
        ours = [_fps(results[p.label][s]) for s in sizes]
        paper = [PAPER_TABLE_I[p.label][s] for s in sizes]
        lines.append(f"| {p.label} | " + " | ".join(" / ".join(map(str, c)) for c in ours) + f" | {_rate_ci(ours)} | "
                     + " | ".join(" / ".join(map(str, c)) for c in paper) + f" | {_rate(paper):.2f} |")
    return lines


def table_ii(results) -> list[str]:
    lines = ["| Policy | Fail | Partial | Success | Success [Wilson 95 %] | Paper F / P / S | Paper % |",
             "|---|---|---|---|---|---|---|"]
    for p in POLICIES:
        c = _fps(results[p.label][ZERO_SHOT_SIZE_ML])
        paper = PAPER_TABLE_II[p.label]
        lines.append(f"| {p.label} | {c[0]} | {c[1]} | {c[2]} | {_rate_ci([c])} | {' / '.join(map(str, paper))} | "
                     f"{_rate([paper]):.2f} |")
    return lines


def reason_kind(reason: str) -> str:
    """An outcome's reason with its numbers taken out ("plunger depressed 72% of its stroke" -> "... N% ...")."""
    return re.sub(r"\d+(\.\d+)?", "N", str(reason or "")).strip() or "(none)"


def reasons_table(results, sizes) -> list[str]:
    """Per policy and size: how the trials ended (reason kinds with counts) and the mean plunger travel."""
    lines = ["| Policy | size | mean plunger fraction | how the trials ended |", "|---|---|---|---|"]
    for p in POLICIES:
        for s in sizes:
            recs = results[p.label].get(s) or []
            if not recs:
                continue
            kinds = Counter(f"{r.get('outcome')}: {reason_kind(r.get('reason'))}" for r in recs)
            frac = [float(r["plunger_fraction"]) for r in recs if r.get("plunger_fraction") is not None]
            mean = f"{sum(frac) / len(frac):.2f}" if frac else ""
            ended = "; ".join(f"{k} ({n})" for k, n in kinds.most_common())
            lines.append(f"| {p.label} | {s} mL | {mean} | {ended} |")
    return lines


def _example(results, size: int, label: str) -> dict | None:
    recs = results[label].get(size) or []
    return recs[0] if recs else None


def figures(results, sizes: list[int], fig_dir: Path) -> list[str]:
    """Write the PNGs; returns their file names."""
    _matplotlib()
    import matplotlib.pyplot as plt
    import numpy as np

    fig_dir.mkdir(parents=True, exist_ok=True)
    labels = [p.label for p in POLICIES]
    # Fig. 7: (a) success per policy (trained sizes), ours vs paper; (b) success per size and policy.
    trained = [s for s in sizes if s in TRAIN_SIZES_ML]
    fig, ax = plt.subplots(1, 2, figsize=(10, 3.6))
    ours = [_rate([_fps(results[lb][s]) for s in trained]) for lb in labels]
    paper = [_rate([PAPER_TABLE_I[lb][s] for s in trained]) for lb in labels]
    x = np.arange(len(labels))
    ax[0].bar(x - 0.2, ours, 0.4, label="this simulation")
    ax[0].bar(x + 0.2, paper, 0.4, label="paper (real hand)")
    ax[0].set_xticks(x, labels)
    ax[0].set_ylabel("success %")
    ax[0].set_ylim(0, 105)
    ax[0].set_title(f"(a) policies, {'/'.join(map(str, trained))} mL")
    ax[0].legend(fontsize=8)
    for k, lb in enumerate(labels):
        ax[1].bar(
            np.arange(len(sizes)) + (k - 1) * 0.27, [_rate([_fps(results[lb][s])]) for s in sizes], 0.27, label=lb
        )
    ax[1].set_xticks(
        np.arange(len(sizes)), [f"{s} mL" + (" (unseen)" if s == ZERO_SHOT_SIZE_ML else "") for s in sizes]
    )
    ax[1].set_ylim(0, 105)
    ax[1].set_title("(b) syringe sizes")
    ax[1].legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(fig_dir / FIGURES[0], dpi=110)
    plt.close(fig)

    # Fig. 6: the thumb's force and CoP errors over one episode per policy, contact periods shaded.
    size = trained[0] if trained else sizes[0]
    fig, ax = plt.subplots(2, 3, figsize=(12, 5), sharex=True)
    for k, lb in enumerate(labels):
        rec = _example(results, size, lb)
        if rec is None:
            continue
        tr = rec["thumb_trace"]
        t = np.arange(len(tr["in_contact"])) / 30.0
        contact = np.array(tr["in_contact"], dtype=bool)
        for row, (key, unit) in enumerate(
            (("force_error_n", "force error F_d - F_t (N)"), ("cop_error_mm", "CoP error |C_d - C_t| (mm)"))
        ):
            a = ax[row, k]
            for j in range(len(t)):
                a.axvspan(t[j] - 1 / 60, t[j] + 1 / 60, color="#c8f0c8" if contact[j] else "#f6d0d0", lw=0)
            a.plot(t, np.array([np.nan if v is None else v for v in tr[key]], dtype=float), color="k", lw=1)
            a.set_ylabel(unit, fontsize=8)
            if row == 0:
                a.set_title(f"{lb} ({size} mL, seed {rec['seed']}: {rec['outcome']})", fontsize=9)
            else:
                a.set_xlabel("t (s)")
    fig.suptitle("thumb: green = in contact, red = not in contact", fontsize=9)
    fig.tight_layout()
    fig.savefig(fig_dir / FIGURES[1], dpi=110)
    plt.close(fig)

    # Fig. 5: DexTac's original (eq. 8) vs tactile-modified (eqs. 9-10) thumb position command.
    fig, ax = plt.subplots(1, 3, figsize=(12, 3.2))
    rec = _example(results, size, "DexTac")
    if rec is not None:
        tr = rec["thumb_trace"]
        xp = np.array([[np.nan if v is None else v for v in row] for row in tr["x_p_mm"]], dtype=float)
        xr = np.array([[np.nan if v is None else v for v in row] for row in tr["x_r_mm"]], dtype=float)
        t = np.arange(len(xp)) / 30.0
        for j, axis in enumerate("xyz"):
            ax[j].plot(t, xp[:, j], label="original command x_p (eq. 8)")
            ax[j].plot(t, xr[:, j], label="tactile-modified x_r (eqs. 9-10)")
            ax[j].set_title(f"thumb {axis} (mm, hand base frame)", fontsize=9)
            ax[j].set_xlabel("t (s)")
        ax[0].legend(fontsize=7)
        fig.suptitle(f"DexTac, {size} mL, seed {rec['seed']} ({rec['outcome']})", fontsize=9)
    fig.tight_layout()
    fig.savefig(fig_dir / FIGURES[2], dpi=110)
    plt.close(fig)
    return list(FIGURES)


def write_report(suite_plan, stage_records: dict[str, dict], report_dir: Path) -> Path:
    """``report_dir/report.md`` of one suite's run: Tables I-II (suites that run them), then each further
    suite's section, the learning curves, the stages, seeds and wall times; and ``trials.jsonl``."""
    sp = suite_plan
    done = set(stage_records)  # a partial run (--report_only=true) reports what has finished
    lines = [
        f"# DexTac experiments: suite `{sp.suite}`, scale `{sp.plan.scale_name}`",
        "",
        "Learned policies on the simulated GX11 (MuJoCo), evaluated with `lerobot-eval`. Generated by "
        "`lerobot-dextac-experiments`; every number below is read from the per-episode outcome records in "
        "`trials.jsonl` (the physics decides each outcome, see docs/physics.md).",
        "",
        *_tables_sections(sp, done, report_dir),
        *_suite_sections(sp, report_dir, done),
        *_learning_section(sp, report_dir),
        *_suite_costs_section(sp, stage_records),
        *_provenance_sections(stage_records, sp.plan.out),
    ]
    report_dir.mkdir(parents=True, exist_ok=True)
    _write_trials(sp, done, report_dir / "trials.jsonl")
    path = report_dir / "report.md"
    path.write_text("\n".join(lines))
    return path


def _tables_sections(sp, done: set[str], report_dir: Path) -> list[str]:
    """Tables I-II, how their trials ended and Figs. 5-7, once every eval stage of the tables has finished."""
    suite_sizes = sp.table_sizes()
    table_evals = [sp.ablation.evals[(p.key, s)].name for p in POLICIES for s in suite_sizes]
    missing = [n for n in table_evals if n not in done]
    if missing:
        return [f"Tables I-II: {len(table_evals) - len(missing)} of {len(table_evals)} eval stages have finished; "
                "the tables wait for all of them.", ""]
    if not suite_sizes:
        return []
    trials = {s: sp.plan.scale.trials(s) for s in suite_sizes}
    flat = stage_results(sp.plan.out, {(p.label, size): sp.ablation.evals[(p.key, size)] for p in POLICIES
                                       for size in suite_sizes}, lambda key: trials[key[1]])
    results = {p.label: {size: flat[(p.label, size)] for size in suite_sizes} for p in POLICIES}
    physics = require_one_physics(results)
    trained = [s for s in suite_sizes if s in TRAIN_SIZES_ML]
    lines = [f"Physics version of Tables I-II: `{physics or 'none recorded (before physics versions)'}` "
             "(`lerobot_dextac.sim.physics_version`, a hash of every physical figure); success rates carry "
             "Wilson 95 % intervals.", ""]
    if trained:
        lines += ["## Table I: policies across syringe sizes (F / P / S)", "", *table_i(results, trained), ""]
        significance = cop_significance(results, trained)
        lines += [significance, ""] if significance else []
    if ZERO_SHOT_SIZE_ML in suite_sizes:
        lines += [f"## Table II: zero-shot, unseen {ZERO_SHOT_SIZE_ML} mL syringe", "", *table_ii(results), ""]
        significance = cop_significance(results, [ZERO_SHOT_SIZE_ML])
        lines += [significance, ""] if significance else []
    names = figures(results, suite_sizes, report_dir)
    return lines + [
        "## How the trials ended",
        "",
        "From each trial's outcome record (`reason`; the physics decides it, docs/physics.md):",
        "",
        *reasons_table(results, suite_sizes),
        "",
        "## Figures",
        "",
        f"- Fig. 7: ![success]({names[0]})",
        f"- Fig. 6: ![thumb errors]({names[1]})",
        f"- Fig. 5: ![tactile command]({names[2]})",
        "",
    ]


def _learning_section(sp, report_dir: Path) -> list[str]:
    curves = learning_curves(sp.plan.out, [st.name for st in sp.stages])
    training = training_figure(curves, report_dir)
    if not training:
        return []
    return [
        "## Learning curves",
        "",
        "lerobot-train's logged losses (normalised targets; `l1_*` per action group):",
        "",
        *curve_table(curves),
        "",
        f"![training loss]({training})",
        "",
    ]


def _suite_costs_section(sp, stage_records: dict[str, dict]) -> list[str]:
    """What each suite took that this run holds every stage of: the summed wall time of its stages' records, what
    running that suite alone from an empty folder costs (a stage two suites share counts in both), and the CPUs
    the records name (docs/experiments.md collects these per scale)."""
    from lerobot_dextac.experiments.plan import SUITES, plan_suite

    have = {st.name for st in sp.stages}
    rows = []
    for suite in SUITES:
        names = [st.name for st in plan_suite(suite, sp.plan.scale_name, sp.plan.out).stages]
        if not set(names) <= have:
            continue
        recs = [stage_records[n] for n in names if n in stage_records]
        wall_s = sum(float(r.get("wall_s", 0.0)) for r in recs)
        cpus = sorted({_record_cpu(r) or "not recorded" for r in recs})
        trainings = sum(n.startswith("train_") for n in names)
        rows.append(f"| `{suite}` | {len(recs)} of {len(names)} ({trainings} trainings) | {_duration(wall_s)} | "
                    f"{'; '.join(cpus) or '-'} |")
    return ["## What each suite took", "",
            f"Scale `{sp.plan.scale_name}`: the summed wall time of each suite's finished stages, as recorded (a "
            "stage continued across runs counts all its parts).", "",
            "| suite | stages finished | wall time | CPU |", "|---|---|---|---|", *rows, ""]


def _provenance_sections(stage_records: dict[str, dict], out: Path) -> list[str]:
    """Seeds, every stage's commands and wall time, the hardware and versions, and a person's notes if any."""
    seeds = {name: rec.get("seeds") for name, rec in stage_records.items() if rec.get("seeds")}
    lines = [
        "## Seeds",
        "",
        "Demonstration and evaluation seeds per stage (disjoint; tuning used seeds below 1000):",
        "",
        *(f"- `{name}`: {s[0]}-{s[-1]} ({len(s)})" for name, s in seeds.items()),
        "",
        "## Stages, commands and wall time",
        "",
        f"Hardware (as the stage records name it): {'; '.join(_cpus(stage_records))}; {platform.platform()}; "
        "policies on CPU.",
        "",
        "| stage | wall (s) | command |",
        "|---|---|---|",
    ]
    for name, rec in stage_records.items():
        cmd = " ; ".join(" ".join(c) for c in rec.get("commands", []))
        lines.append(f"| {name} | {rec.get('wall_s', '')} | `{cmd}` |")
    total = sum(float(r.get("wall_s", 0.0)) for r in stage_records.values())
    versions = next(iter(stage_records.values()), {}).get("versions", {})
    lines += ["", f"Total wall time of the stages: {total / 60:.1f} min.", "",
              "Versions: " + ", ".join(f"{k} {v}" for k, v in versions.items()), ""]
    notes = out / "notes.md"
    if notes.is_file():  # a person's analysis of this run, kept with the generated tables
        lines += [notes.read_text().strip(), ""]
    return lines


def _duration(wall_s: float) -> str:
    """Seconds under two minutes, minutes under two hours, then hours (with the minutes)."""
    if wall_s < 120:
        return f"{wall_s:.0f} s"
    return f"{wall_s / 60:.0f} min" if wall_s < 7200 else f"{wall_s / 3600:.2f} h ({wall_s / 60:.0f} min)"


def _record_cpu(rec: dict) -> str | None:
    """The CPU a stage record names (``versions.cpu``), None in records written before it was recorded."""
    return rec.get("versions", {}).get("cpu")


def _cpus(stage_records: dict[str, dict]) -> list[str]:
    """The CPUs the stages ran on (records before the CPU was recorded: this machine's, marked so)."""
    from lerobot_dextac.experiments.stages import cpu_description

    named = {_record_cpu(r) for r in stage_records.values()}
    return sorted(c for c in named if c) + ([f"{cpu_description()} (this machine; not recorded)"]
                                            if None in named or not named else [])


def _write_trials(sp, done: set[str], path: Path) -> None:
    """Every finished trial of the run, named by its eval stage (the traces stay in the eval folders)."""
    with open(path, "w") as fh:
        for st in sp.stages:
            if "policy" not in st.config or st.name not in done:
                continue
            for r in sorted(read_outcomes(sp.plan.out / st.name), key=lambda r: r["seed"])[: len(st.seeds)]:
                slim = {k: v for k, v in r.items() if k != "thumb_trace"}
                fh.write(json.dumps({"stage": st.name, "policy": st.config["policy"]["label"], **slim}) + "\n")
