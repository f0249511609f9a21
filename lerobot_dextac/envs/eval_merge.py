"""One ``lerobot-eval`` result from runs over disjoint seed ranges.

An eval splits across processes (or machines) by seed range: ``lerobot-eval --seed=S --eval.n_episodes=N``
runs seeds S..S+N-1, and every DexTac episode depends on its seed alone, so the parts together give the
same per-seed outcomes as one run. :func:`merge_eval_outputs` writes LeRobot's ``eval_info.json`` for the
union: the parts' per-task lists joined in seed order and the per-group and overall aggregates recomputed
as ``lerobot_eval.eval_policy_all`` computes them, plus the parts' outcome records
(``dextac_outcomes/``), so ``lerobot-dextac-report`` reads the merged folder as it reads one run.

A part's seeds come from its outcome records (the env writes one per episode, with its seed); a last,
partly used batch runs surplus episodes on the next seeds, which belong to the next part, so only the first
``n_episodes`` records of each part count. Seeds used by two parts are an error.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

from lerobot_dextac.envs.configs import OUTCOME_SUBDIR

EVAL_INFO = "eval_info.json"
MERGED_RECORDS = "merged.jsonl"


class EvalMergeError(ValueError):
    pass


def outcome_records(part: Path) -> list[dict]:
    out = []
    for path in sorted((part / OUTCOME_SUBDIR).glob("*.jsonl")):
        out += [json.loads(line) for line in path.read_text().splitlines() if line.strip()]
    return sorted(out, key=lambda r: r["seed"])


def _nanmean(xs: list) -> float:
    vals = [float(x) for x in xs if x is not None and not (isinstance(x, float) and math.isnan(x))]
    return sum(vals) / len(vals) if vals else float("nan")


def _aggregate(acc: dict[str, list]) -> dict:
    """lerobot_eval.eval_policy_all's per-group / overall aggregate of the accumulated lists."""
    return {
        "avg_sum_reward": _nanmean(acc["sum_rewards"]),
        "avg_max_reward": _nanmean(acc["max_rewards"]),
        "pc_success": _nanmean(acc["successes"]) * 100 if acc["successes"] else float("nan"),
        "n_episodes": len(acc["sum_rewards"]),
        "video_paths": list(acc["video_paths"]),
        "predicted_video_paths": list(acc["predicted_video_paths"]),
    }


LIST_KEYS = ("sum_rewards", "max_rewards", "successes", "video_paths", "predicted_video_paths")


def merge_eval_outputs(parts: list[str | Path], output_dir: str | Path) -> dict:
    """Merge lerobot-eval output folders (each with eval_info.json and dextac_outcomes/) into
    ``output_dir``; returns the merged eval_info."""
    if len(parts) < 1:
        raise EvalMergeError("no lerobot-eval output folders to merge")
    loaded = []
    for p in map(Path, parts):
        if not (p / EVAL_INFO).is_file():
            raise EvalMergeError(f"{p} has no {EVAL_INFO}: not a finished lerobot-eval --output_dir")
        info = json.loads((p / EVAL_INFO).read_text())
        n = int(info["overall"]["n_episodes"])
        records = outcome_records(p)
        if len(records) < n:
            raise EvalMergeError(f"{p}: {len(records)} outcome records in {OUTCOME_SUBDIR}/ for {n} episodes "
                                 "(recorded with --env.outcome_dir elsewhere?); the seeds of its episodes are unknown")
        loaded.append((p, info, records[:n]))
    loaded.sort(key=lambda x: x[2][0]["seed"] if x[2] else math.inf)
    seen: dict[int, Path] = {}
    for p, _, records in loaded:
        for r in records:
            if r["seed"] in seen:
                raise EvalMergeError(f"seed {r['seed']} was run by both {seen[r['seed']]} and {p}: the parts' seed "
                                     "ranges (--seed .. --seed + --eval.n_episodes - 1) must not overlap")
            seen[r["seed"]] = p

    tasks: dict[tuple, dict] = {}
    for _, info, _ in loaded:
        for t in info["per_task"]:
            key = (t["task_group"], t["task_id"])
            acc = tasks.setdefault(key, {"task_group": t["task_group"], "task_id": t["task_id"],
                                         "metrics": {k: [] for k in LIST_KEYS}})
            for k in LIST_KEYS:
                acc["metrics"][k].extend(t["metrics"].get(k, []))
    groups: dict[str, dict] = {}
    overall = {k: [] for k in LIST_KEYS}
    for t in tasks.values():
        g = groups.setdefault(t["task_group"], {k: [] for k in LIST_KEYS})
        for k in LIST_KEYS:
            g[k].extend(t["metrics"][k])
            overall[k].extend(t["metrics"][k])
    eval_s = max(float(info["overall"].get("eval_s", 0.0)) for _, info, _ in loaded)  # the parts ran side by side
    merged = {
        "per_task": list(tasks.values()),
        "per_group": {g: _aggregate(acc) for g, acc in groups.items()},
        "overall": {**_aggregate(overall), "eval_s": eval_s,
                    "eval_ep_s": eval_s / max(1, len(overall["sum_rewards"]))},
        "dextac_parts": [{"output_dir": str(p), "seeds": [r["seed"] for r in records],
                          "n_episodes": int(info["overall"]["n_episodes"])} for p, info, records in loaded],
    }
    out = Path(output_dir)
    if (out / EVAL_INFO).exists():
        raise EvalMergeError(f"{out / EVAL_INFO} exists: merge into a new folder")
    (out / OUTCOME_SUBDIR).mkdir(parents=True, exist_ok=True)
    with open(out / OUTCOME_SUBDIR / MERGED_RECORDS, "w") as fh:
        for _, _, records in loaded:
            fh.writelines(json.dumps(r) + "\n" for r in records)
    tmp = out / (EVAL_INFO + ".tmp")
    tmp.write_text(json.dumps(merged, indent=2))
    tmp.replace(out / EVAL_INFO)  # written last: a folder with eval_info.json is a finished merge
    return merged

