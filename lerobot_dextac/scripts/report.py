"""``lerobot-dextac-report --eval_dirs='[EVAL_DIR,...]'``: the paper's F/P/S table from ``lerobot-eval``
runs of the ``dextac_syringe`` env, one row per controller mode (or ``--labels`` label) in the order given,
one column group per syringe size. Run directories of one mode but different sizes (one replay checkpoint
and lerobot-eval run per size) merge into one row; two of one mode and size stay apart, named by folder.

lerobot-eval's ``eval_info.json`` keeps only success per episode, so the env also writes one JSON line per
finished episode into ``<EVAL_DIR>/dextac_outcomes/`` (or ``--env.outcome_dir``; pass that folder here
instead). Per syringe size the report keeps the ``n_episodes`` records with the lowest seeds that
eval_info.json counted (lerobot-eval seeds episodes ``--seed``, ``--seed``+1, ...; the surplus episodes of a
last, partly used batch are the highest seeds and are discarded by lerobot-eval as well), and checks that
their success count equals eval_info's ``pc_success``.

Example::

    lerobot-dextac-report --eval_dirs='[outputs/eval/position,outputs/eval/force,outputs/eval/force_cop]' \
        --json=table.json
    lerobot-dextac-report --eval_dirs='[outputs/eval/30_force,outputs/eval/50_force,outputs/eval/60_force]'
    lerobot-dextac-report --eval_dirs='[outputs/eval/a,outputs/eval/b]' --labels='[w/o CoP,DexTac]' --reasons=true
"""

from __future__ import annotations

import json
import math
import re
import sys
from collections import Counter
from dataclasses import dataclass
from pathlib import Path

from lerobot_dextac.scripts._args import parse_cli
from lerobot_dextac.scripts.tables import fps_table, label_width

PROG = "lerobot-dextac-report"

OUTCOME_SUBDIR = "dextac_outcomes"  # = lerobot_dextac.envs.configs.OUTCOME_SUBDIR (not imported: keep this light)
OUTCOMES = ("failure", "partial", "success")
_GROUP_RE = re.compile(r"^dextac_syringe_(\d+)ml$")


class ReportError(ValueError):
    pass


def _record_files(path: Path) -> list[Path]:
    d = path / OUTCOME_SUBDIR if (path / OUTCOME_SUBDIR).is_dir() else path
    return sorted(d.glob("*.jsonl"))


def load_run(path: str | Path) -> dict:
    """One eval run: {"path", "controller", "sizes": {size_ml: [records]}, "eval_info": dict | None}."""
    path = Path(path)
    if not path.is_dir():
        raise ReportError(f"{path}: not a directory")
    files = _record_files(path)
    if not files:
        raise ReportError(f"{path}: no outcome records (*.jsonl) in {path / OUTCOME_SUBDIR} or {path}; was it "
                          "evaluated with --env.type=dextac_syringe and an outcome dir?")
    by_size: dict[int, dict[int, dict]] = {}
    for f in files:
        for i, line in enumerate(f.read_text().splitlines(), 1):
            if not line.strip():
                continue
            try:
                r = json.loads(line)
                size, seed, outcome = int(r["syringe_ml"]), int(r["seed"]), r["outcome"]
            except (json.JSONDecodeError, KeyError, TypeError, ValueError) as err:
                raise ReportError(f"{f}:{i}: not an outcome record ({err})") from None
            if outcome not in OUTCOMES:
                raise ReportError(f"{f}:{i}: unknown outcome {outcome!r}; allowed: {list(OUTCOMES)}")
            seen = by_size.setdefault(size, {})
            if seed in seen:
                raise ReportError(f"{path}: two records of {size} mL seed {seed}: the outcome dir holds several "
                                  "runs; give each lerobot-eval run its own --output_dir / --env.outcome_dir")
            seen[seed] = r
    info_path = path / "eval_info.json"
    eval_info = json.loads(info_path.read_text()) if info_path.is_file() else None
    sizes: dict[int, list[dict]] = {}
    for size, recs in by_size.items():
        ordered = [recs[s] for s in sorted(recs)]
        if eval_info is not None:
            group = (eval_info.get("per_group") or {}).get(f"dextac_syringe_{size}ml")
            if group is None:
                raise ReportError(f"{info_path}: no group dextac_syringe_{size}ml, but records of {size} mL exist")
            n = int(group["n_episodes"])
            if len(ordered) < n:
                raise ReportError(f"{path}: {size} mL: eval_info counts {n} episodes but only {len(ordered)} "
                                  "outcome records exist")
            ordered = ordered[:n]
            n_succ = sum(r["outcome"] == "success" for r in ordered)
            pc = float(group["pc_success"])
            if not math.isclose(100.0 * n_succ / max(n, 1), pc, abs_tol=1e-6):
                raise ReportError(f"{path}: {size} mL: records give {n_succ}/{n} successes but eval_info.json "
                                  f"pc_success = {pc}")
        sizes[size] = ordered
    controllers = sorted({r.get("controller", "?") for recs in sizes.values() for r in recs})
    return {"path": str(path), "controller": "+".join(controllers), "sizes": sizes, "eval_info": eval_info}


def _mean(values: list[float]) -> float:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    return sum(vals) / len(vals) if vals else float("nan")


def summarize(run: dict, label: str) -> dict:
    recs = [r for rs in run["sizes"].values() for r in rs]
    counts = {s: Counter(r["outcome"] for r in rs) for s, rs in run["sizes"].items()}
    n = len(recs)
    n_succ = sum(r["outcome"] == "success" for r in recs)
    return {
        "label": label,
        "path": run["path"],
        "controller": run["controller"],
        "n_episodes": n,
        "counts": {s: {o: c[o] for o in OUTCOMES} for s, c in counts.items()},
        "success_rate_pc": 100.0 * n_succ / max(n, 1),
        # Mean over episodes and fingers of each episode's mean |F_d - F_t| (N) and |C_d - C_t| (mm).
        "mean_force_error_n": _mean([v for r in recs for v in (r.get("mean_force_error_n") or {}).values()]),
        "mean_cop_error_mm": _mean([v for r in recs for v in (r.get("mean_cop_error_mm") or {}).values()]),
        "reasons": dict(Counter(r.get("reason", "") for r in recs).most_common()),
    }


def _merge(runs: list[dict]) -> dict:
    """Runs of disjoint syringe sizes as one (e.g. one replay checkpoint and eval per size)."""
    sizes: dict[int, list[dict]] = {}
    for r in runs:
        sizes.update(r["sizes"])
    controllers = sorted({c for r in runs for c in r["controller"].split("+")})
    return {"path": ", ".join(r["path"] for r in runs), "controller": "+".join(controllers), "sizes": sizes,
            "eval_info": None}


def _rows(runs: list[dict], labels: list[str], explicit: bool) -> list[tuple[str, dict]]:
    """One row per label, in first-seen order: runs sharing a label merge when their sizes are disjoint.
    Runs of one default label (mode) that overlap in size stay apart, labelled by folder; overlapping
    runs under one explicit label are an error."""
    groups: dict[str, list[dict]] = {}
    for run, label in zip(runs, labels, strict=True):
        groups.setdefault(label, []).append(run)
    rows = []
    for label, group in groups.items():
        all_sizes = [s for r in group for s in r["sizes"]]
        if len(set(all_sizes)) == len(all_sizes):
            rows.append((label, group[0] if len(group) == 1 else _merge(group)))
        elif explicit:
            raise ReportError(f"label {label!r} is given to several eval dirs holding the same syringe size "
                              f"({', '.join(r['path'] for r in group)}); give them distinct --labels")
        else:
            rows.extend((f"{label} ({Path(r['path']).name})", r) for r in group)
    return rows


def report(paths: list[str], labels: list[str] | None = None) -> tuple[str, list[dict]]:
    """The table text and one summary per row. Eval dirs with the same label (default: their controller
    mode) and different syringe sizes make one row, so per-size runs give the paper's table."""
    if labels is not None and len(labels) != len(paths):
        raise ReportError(f"--labels gives {len(labels)} labels for {len(paths)} eval dirs")
    runs = [load_run(p) for p in paths]
    versions = sorted({r.get("physics_version") or "none recorded" for run in runs for recs in run["sizes"].values()
                       for r in recs})
    if len(versions) > 1:
        raise ReportError(f"these eval dirs ran on {len(versions)} physics versions {versions}: results of different "
                          "physics never share a table; report each physics on its own")
    rows = _rows(runs, labels or [r["controller"] for r in runs], explicit=labels is not None)
    summaries = [summarize(run, label) for label, run in rows]
    sizes = sorted({s for r in runs for s in r["sizes"]})
    table_rows = [(s["label"], {size: Counter(c) for size, c in s["counts"].items()}) for s in summaries]
    text = fps_table(table_rows, sizes, label_header="policy / controller")
    text += f"\nphysics version: {versions[0]}"
    width = label_width([s["label"] for s in summaries])
    text += "\n\n" + f"{'':<{width}}{'episodes':>10}{'|F err| N':>12}{'|CoP err| mm':>14}"
    for s in summaries:
        text += (f"\n{s['label']:<{width}}{s['n_episodes']:>10}{s['mean_force_error_n']:>12.3f}"
                 f"{s['mean_cop_error_mm']:>14.3f}")
    return text, summaries


@dataclass
class ReportConfig:
    """The paper's F/P/S table from lerobot-eval runs of the dextac_syringe env."""

    # lerobot-eval --output_dir folders (or their outcome-record folders), one row each, e.g. --eval_dirs='[a,b]'.
    eval_dirs: list[str]
    # Row labels, one per eval dir in the same order, e.g. --labels='[w/o CoP,DexTac]' (default: controller mode).
    labels: list[str] | None = None
    # Also list each row's outcome reasons with their counts.
    reasons: bool = False
    # Also write the rows as JSON to this file.
    json: str | None = None

    def __post_init__(self) -> None:
        if not self.eval_dirs or not all(self.eval_dirs):
            raise ValueError(f"--eval_dirs={self.eval_dirs} names no folder; give the lerobot-eval --output_dir "
                             "folders, e.g. --eval_dirs='[outputs/eval/a,outputs/eval/b]'")
        if self.labels is not None and len(self.labels) != len(self.eval_dirs):
            raise ValueError(f"--labels={self.labels} gives {len(self.labels)} labels for {len(self.eval_dirs)} "
                             "eval dirs; give one label per --eval_dirs entry, or none")


def main(argv: list[str] | None = None) -> int:
    cfg = parse_cli(ReportConfig, argv, PROG)
    try:
        text, summaries = report(cfg.eval_dirs, cfg.labels)
    except ReportError as err:
        print(f"{PROG}: error: {err}", file=sys.stderr)
        return 2
    print(text)
    if cfg.reasons:
        for s in summaries:
            print(f"\n{s['label']}:")
            for reason, n in s["reasons"].items():
                print(f"  {n:>4}  {reason}")
    if cfg.json:
        Path(cfg.json).write_text(json.dumps(summaries, indent=1, default=str))
    return 0


if __name__ == "__main__":
    sys.exit(main())
