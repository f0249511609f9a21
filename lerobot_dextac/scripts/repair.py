"""``lerobot-dextac-repair --root=ROOT``: make a dataset whose recording was killed loadable again.

Keeps every completed episode (of ``lerobot-dextac-demos`` or of stock ``lerobot-record``, whose killed
session leaves a data file without its footer and no episode metadata), moves every file it replaces
or drops into ``ROOT/.repair/`` (nothing is deleted), rewrites the totals and stats, and reports what
it rebuilt and dropped. Then ``lerobot-record --resume=true`` or ``lerobot-dextac-demos --resume=true``
continues the dataset. See :mod:`lerobot_dextac.datasets.repair`.

Example: lerobot-dextac-repair --root=data/demos/dextac_30ml --repo_id=local/dextac_30ml
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

from lerobot_dextac.scripts._args import parse_cli

PROG = "lerobot-dextac-repair"


@dataclass
class RepairConfig:
    """Make a dataset whose recording was killed loadable again, keeping every completed episode."""

    # Root of the dataset to repair (the folder holding meta/ and data/).
    root: str
    # Repo id to open the dataset with after the repair (LeRobot's --repo_id; a local one needs no real one).
    repo_id: str = "local/dextac"
    # Load the repaired dataset and run the integrity check on it (false: skip, e.g. to save time).
    check: bool = True

    def __post_init__(self) -> None:
        if not self.root:
            raise ValueError(f"--root must name the dataset folder, got {self.root!r}")
        if not self.repo_id:
            raise ValueError(f"--repo_id must not be empty, got {self.repo_id!r}")


def main(argv: list[str] | None = None) -> int:
    cfg = parse_cli(RepairConfig, argv, PROG)
    from lerobot_dextac.datasets.repair import repair_dataset

    try:
        report = repair_dataset(cfg.root)
    except (FileNotFoundError, RuntimeError) as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 1
    if cfg.check and report["episodes"]:
        from lerobot_dextac.datasets.integrity import check_dataset

        rep = check_dataset(cfg.root, cfg.repo_id)
        report["integrity_ok"] = rep.ok
        report["integrity_failures"] = rep.failures
    print(json.dumps(report, indent=1))
    if report["dropped_episodes"]:
        print(f"dropped unfinished episode(s) {report['dropped_episodes']}; kept {report['episodes']} "
              f"({report['frames']} frames)", file=sys.stderr)
    return 0 if report.get("integrity_ok", True) else 1


if __name__ == "__main__":
    sys.exit(main())
