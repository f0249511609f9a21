"""``lerobot-dextac-demos``: scripted hand-by-hand demonstrations on the simulated hand, written as a
LeRobotDataset v3 as fast as the simulation runs (no 30 Hz wall-clock wait).

It drives the very same ``gex_dextac`` robot and ``gex_kinesthetic`` teleoperator that lerobot-record
uses, in the same order (get_observation -> get_action -> send_action), and builds frames with LeRobot's
``build_dataset_frame``, so the columns are those of a lerobot-record dataset plus the three (415, 3)
marker clouds ``observation.tactile.<finger>_markers_disp_10um``. It takes lerobot-record's ``--dataset.*``
(LeRobot's ``DatasetRecordConfig``: ``repo_id``, ``root``, ``num_episodes``, ``video``, ``rgb_encoder.*``,
``push_to_hub``, ``private``, ``tags``, ...); ``{size}`` in ``repo_id``/``root``/``single_task`` is the
syringe size, one dataset per size (defaults: repo id ``local/dextac_{size}ml``, root
``$HF_LEROBOT_HOME/<repo id>``).

Example: lerobot-dextac-demos --sizes='[30,50,60]' --dataset.num_episodes=30 --dataset.root='data/demos/dextac_{size}ml'

``--workers=N`` splits each size's seeds into N contiguous ranges, records each range in its own
process (this command itself, one dataset per range) and merges them in seed order with LeRobot's
``aggregate_datasets``. Demonstrations are deterministic per seed, so the merged dataset holds the same
frames as one process would have written.
"""

from __future__ import annotations

import json
import os

from lerobot_dextac.datasets.schema import read_episode_log
from lerobot_dextac.recording.demos import parse_config, record_size, record_size_in_parallel

# SVT-AV1 (LeRobot's AV1 encoder) prints about 20 info lines per stream it opens, 140 per episode of seven
# cameras, to stderr from C; its SVT_LOG level 1 keeps errors only. Workers inherit it. An SVT_LOG the user
# set wins.
SVT_LOG_ERRORS_ONLY = "1"


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    os.environ.setdefault("SVT_LOG", SVT_LOG_ERRORS_ONLY)
    init_logging()
    try:
        cfg = parse_config(argv)
    except ValueError as err:
        raise SystemExit(f"lerobot-dextac-demos: {err}") from None
    d = cfg.dataset
    summaries = []
    for size in cfg.sizes:
        repo_id, root, task = cfg.target(size)
        if cfg.workers > 1 and d.num_episodes > 1:
            summaries.append(record_size_in_parallel(cfg, size, min(cfg.workers, d.num_episodes)))
        else:
            summaries.append(
                record_size(
                    size,
                    d.num_episodes,
                    root,
                    repo_id,
                    resume=cfg.resume,
                    verbose=True,
                    start=cfg.start,
                    image_hw=tuple(cfg.image_hw),
                    seed=cfg.seed,
                    use_videos=d.video,
                    max_frames=cfg.max_frames_per_demo(),
                    rgb_encoder=d.rgb_encoder,
                    task=task,
                    streaming_encoding=d.streaming_encoding,
                    encoder_threads=d.encoder_threads,
                )
            )
        if d.push_to_hub:
            from lerobot_dextac.datasets.card import push_dataset

            push_dataset(root, repo_id, tags=d.tags, private=d.private, episodes=read_episode_log(root))
            summaries[-1]["pushed_to_hub"] = repo_id
        print(json.dumps(summaries[-1]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
