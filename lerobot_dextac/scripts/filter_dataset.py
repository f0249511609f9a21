"""``lerobot-dextac-filter``: the DexTac sample filter as a dataset-to-dataset step.

Drops every frame whose largest joint change |action - state| is under the threshold (paper: 0.5°)
and writes the kept frames as a new LeRobotDataset. Example:

    lerobot-dextac-filter --src data/demos/dextac_30ml --dst data/demos/dextac_30ml_filtered
"""

from __future__ import annotations

import argparse
import json

from lerobot_dextac.datasets.sample_filter import PAPER_THRESHOLD_DEG, filter_dataset


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="lerobot-dextac-filter", description=__doc__.split("\n\n")[1])
    p.add_argument("--src", required=True, help="source dataset root (only read)")
    p.add_argument("--dst", required=True, help="output dataset root (must not exist or be empty)")
    p.add_argument("--threshold-deg", type=float, default=PAPER_THRESHOLD_DEG,
                   help="keep frames whose largest joint change is at least this, degrees")
    p.add_argument("--src-repo-id", default="local/dextac")
    p.add_argument("--dst-repo-id", default=None, help="default: <src-repo-id>_filtered")
    p.add_argument("--min-frames", type=int, default=1, help="drop episodes left with fewer frames")
    args = p.parse_args(argv)
    summary = filter_dataset(args.src, args.dst, args.threshold_deg, args.src_repo_id, args.dst_repo_id,
                             args.min_frames)
    print(json.dumps({k: v for k, v in summary.items() if k != "episodes"}))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
