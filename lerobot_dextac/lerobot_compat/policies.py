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


def policy_config_from_cli() -> tuple[str, dict | None] | None:
    """The ``--policy.path`` of this process's command line and that checkpoint's saved ``config.json`` (None
    where it cannot be read: a Hub id offline, a folder without one), or None without ``--policy.path``.

    The robot's and the env's configs call this to default their controller mode to the checkpoint's: LeRobot's
    scripts build the robot and the env before, and apart from, the policy. It reads the command line with
    LeRobot's own ``parser.get_path_arg``, as ``EvalPipelineConfig.__post_init__`` does."""
    import json
    from pathlib import Path

    from lerobot.configs import parser

    path = parser.get_path_arg("policy")
    if not path:
        return None
    local = Path(path) / "config.json"
    try:
        if local.is_file():
            return path, json.loads(local.read_text())
        if Path(path).exists():
            return path, None
        from huggingface_hub import hf_hub_download  # a Hub id: its config.json, from the cache when offline

        return path, json.loads(Path(hf_hub_download(path, "config.json")).read_text())
    except Exception as err:  # noqa: BLE001 - no readable config: the caller keeps its default and says so
        logger.info("could not read the config of --policy.path=%s (%s)", path, err)
        return path, None
