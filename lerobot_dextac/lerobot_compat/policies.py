"""Reaches into lerobot-train's dataset stats (the table of every reach: :mod:`lerobot_dextac.lerobot_compat`)."""

from __future__ import annotations

import logging
from collections.abc import Callable

logger = logging.getLogger(__name__)


def replace_action_stats(dataset_meta, action_stats: dict) -> None:
    """Put the policy's target stats where lerobot-train's processors read them (in place)."""
    dataset_meta.stats["action"] = action_stats


def adapt_lerobot_for_dextac_act(dataset_meta, action_stats: Callable[[], dict] | None,
                                 fast_chunk_queries: bool) -> None:
    """The one entry point the ``dextac_act`` constructor calls: LeRobot's dataset reader gets the column-first
    chunk queries (``fast_chunk_queries``), and lerobot-train's action stats become the policy's own target stats
    (``action_stats()``, computed only when a dataset with stats is there)."""
    if fast_chunk_queries:
        from lerobot_dextac.lerobot_compat.datasets import install_fast_chunk_queries

        install_fast_chunk_queries()
    if action_stats is not None and dataset_meta is not None and getattr(dataset_meta, "stats", None) is not None:
        replace_action_stats(dataset_meta, action_stats())
