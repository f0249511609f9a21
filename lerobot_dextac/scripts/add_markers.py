"""``lerobot-dextac-add-markers --root=ROOT``: add the three (415, 3) marker clouds to a dataset recorded
with stock ``lerobot-record --robot.type=gex_dextac`` (sim or real), from the marker logs the robot wrote.

``lerobot-record`` writes the clouds itself (``--robot.dataset_markers``, default on); this is for a dataset
recorded without them (``--robot.dataset_markers=false``, or before): the robot then logs its clouds per
observation (``--robot.log_markers``, on by default when the dataset lacks them; folder
``--robot.marker_log_dir``, default ``$HF_LEROBOT_HOME/marker_logs/gex_dextac/``) and this command joins them
in. Idempotent; the dataset is unchanged if any episode is missing from the logs.
See :mod:`lerobot_dextac.datasets.markers_from_log`.

Example: lerobot-dextac-add-markers --root=data/rec_30ml --logs='[/mnt/logs/gex_dextac]' --check=false
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

from lerobot_dextac.scripts._args import parse_cli

PROG = "lerobot-dextac-add-markers"


@dataclass
class AddMarkersConfig:
    """Add the robot's logged marker clouds to a lerobot-record dataset."""

    # Root of the lerobot-record dataset to complete (the folder holding meta/ and data/).
    root: str
    # Marker log folders, searched recursively, e.g. --logs='[a,b]' (default: $HF_LEROBOT_HOME/marker_logs/gex_dextac).
    logs: list[str] | None = None
    # Repo id to open the dataset with (LeRobot's --repo_id; a local dataset needs no real one).
    repo_id: str = "local/dextac"
    # Recompute force and CoP from the added clouds and compare them with the stored ones (false: skip).
    check: bool = True

    def __post_init__(self) -> None:
        if not self.root:
            raise ValueError(f"--root must name the dataset folder, got {self.root!r}")
        if self.logs is not None and (not self.logs or not all(self.logs)):
            raise ValueError(f"--logs={self.logs} names no folder; give one or more, e.g. --logs='[DIR]', "
                             "or leave it out for $HF_LEROBOT_HOME/marker_logs/gex_dextac")
        if not self.repo_id:
            raise ValueError(f"--repo_id must not be empty, got {self.repo_id!r}")


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    cfg = parse_cli(AddMarkersConfig, argv, PROG)
    from lerobot_dextac.datasets.markers_from_log import MarkerLogError, add_markers_from_logs
    from lerobot_dextac.marker_log import log_root

    logs = cfg.logs or [log_root()]
    try:
        report = add_markers_from_logs(cfg.root, logs, repo_id=cfg.repo_id)
    except (FileNotFoundError, MarkerLogError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 1
    if report["added"] and cfg.check:
        from lerobot_dextac.datasets.markers_from_log import marker_consistency

        report["consistency"] = marker_consistency(cfg.root, cfg.repo_id)  # force/CoP from the clouds == stored
    print(json.dumps({k: v for k, v in report.items() if k != "episodes"}, indent=1))
    return 0 if report.get("consistency", {}).get("ok", True) else 1


if __name__ == "__main__":
    sys.exit(main())
