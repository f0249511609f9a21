"""Splitting a run's seeds over processes: every DexTac episode depends on its seed alone, so demos and
evals split by contiguous seed range and merge back (LeRobot's ``aggregate_datasets``,
:func:`lerobot_dextac.envs.eval_merge.merge_eval_outputs`) to what one process gives."""

from __future__ import annotations


def split_seeds(first_seed: int, n_episodes: int, parts: int) -> list[tuple[int, int]]:
    """(seed, n_episodes) of each part: contiguous ranges, sizes differing by at most one."""
    if n_episodes < 1 or parts < 1:
        raise ValueError(f"need n_episodes >= 1 and parts >= 1, got {n_episodes} and {parts}")
    parts = min(parts, n_episodes)
    sizes = [n_episodes // parts + (1 if k < n_episodes % parts else 0) for k in range(parts)]
    starts = [first_seed + sum(sizes[:k]) for k in range(parts)]
    return list(zip(starts, sizes, strict=False))

