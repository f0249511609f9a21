"""``lerobot-dextac-filter``: the DexTac sample filter as a dataset-to-dataset step.

Drops every frame whose largest joint change |action - state| is under the threshold (paper: 0.5°)
and writes the kept frames as a new LeRobotDataset. The source is ``--src.*``, the output takes
lerobot-record's ``--dataset.*`` names (``repo_id``, ``root``, ``video``, ``push_to_hub``, ``private``,
``tags``). Example:

    lerobot-dextac-filter --src.root=data/demos/dextac_30ml --dataset.root=data/demos/dextac_30ml_f05
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass, field
from pathlib import Path

from lerobot_dextac.datasets.sample_filter import PAPER_THRESHOLD_DEG, filter_dataset


@dataclass
class FilterSourceConfig:
    repo_id: str = "local/dextac"  # repo id to open the source with
    root: str | Path | None = None  # source dataset folder (only read)


@dataclass
class FilterDatasetConfig:
    repo_id: str = ""  # "" = <source repo id>_filtered
    root: str | Path | None = None  # output folder (must not exist or be empty)
    video: bool | None = None  # None: the source's storage (video or PNG images)
    push_to_hub: bool = False  # upload the filtered dataset (LeRobot's push_to_hub, with our card)
    private: bool | None = None  # as lerobot-record's: None defers to the Hub's default
    tags: list[str] | None = None  # extra tags on the Hub card


@dataclass
class FilterConfig:
    src: FilterSourceConfig = field(default_factory=FilterSourceConfig)
    dataset: FilterDatasetConfig = field(default_factory=FilterDatasetConfig)
    threshold_deg: float = PAPER_THRESHOLD_DEG  # keep frames whose largest joint change is at least this, deg
    min_frames: int = 1  # drop episodes left with fewer frames


def main(argv: list[str] | None = None) -> int:
    import draccus
    from lerobot.utils.utils import init_logging

    init_logging()
    cfg = draccus.parse(FilterConfig, args=list(sys.argv[1:] if argv is None else argv))
    if cfg.src.root is None or cfg.dataset.root is None:
        raise SystemExit("lerobot-dextac-filter: give --src.root=SOURCE and --dataset.root=OUTPUT")
    if not cfg.threshold_deg >= 0:
        raise SystemExit(f"lerobot-dextac-filter: --threshold_deg must be >= 0, got {cfg.threshold_deg}")
    d = cfg.dataset
    summary = filter_dataset(cfg.src.root, d.root, cfg.threshold_deg, cfg.src.repo_id, d.repo_id or None,
                             cfg.min_frames, use_videos=d.video)
    if d.push_to_hub:
        from lerobot_dextac.datasets.card import push_dataset
        from lerobot_dextac.datasets.schema import read_episode_log

        push_dataset(d.root, summary["repo_id"], tags=d.tags, private=d.private, episodes=read_episode_log(d.root))
        summary["pushed_to_hub"] = summary["repo_id"]
    print(json.dumps({k: v for k, v in summary.items() if k != "episodes"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
