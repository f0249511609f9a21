"""``lerobot-dextac-add-markers ROOT``: add the three (415, 3) marker clouds to a dataset recorded with
stock ``lerobot-record --robot.type=gex_dextac`` (sim or real), from the marker logs the robot wrote.

LeRobot 0.6.1 stores only scalar and camera features from a robot, so the robot logs its clouds per
observation (``--robot.log_markers``, default on, folder ``--robot.marker_log_dir``, default
``$HF_LEROBOT_HOME/marker_logs/gex_dextac/``); this one command joins them in. Idempotent; the dataset is
unchanged if any episode is missing from the logs. See :mod:`lerobot_dextac.datasets.markers_from_log`.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    p = argparse.ArgumentParser(prog="lerobot-dextac-add-markers", description=__doc__.split("\n\n")[0])
    p.add_argument("root", help="dataset root (the folder holding meta/ and data/)")
    p.add_argument("--logs", nargs="+", default=None,
                   help="marker log folder(s), searched recursively (default: $HF_LEROBOT_HOME/marker_logs/gex_dextac)")
    p.add_argument("--repo-id", default="local/dextac", help="repo id to open the dataset with")
    p.add_argument("--no-check", action="store_true", help="skip recomputing force/CoP from the added clouds")
    args = p.parse_args(argv)
    from lerobot_dextac.datasets.markers_from_log import MarkerLogError, add_markers_from_logs
    from lerobot_dextac.marker_log import log_root

    logs = args.logs or [log_root()]
    try:
        report = add_markers_from_logs(args.root, logs, repo_id=args.repo_id)
    except (FileNotFoundError, MarkerLogError) as err:
        print(f"lerobot-dextac-add-markers: {err}", file=sys.stderr)
        return 1
    if report["added"] and not args.no_check:
        from lerobot_dextac.datasets.markers_from_log import marker_consistency

        report["consistency"] = marker_consistency(args.root, args.repo_id)  # force/CoP from the clouds == stored
    print(json.dumps({k: v for k, v in report.items() if k != "episodes"}, indent=1))
    return 0 if report.get("consistency", {}).get("ok", True) else 1


if __name__ == "__main__":
    sys.exit(main())
