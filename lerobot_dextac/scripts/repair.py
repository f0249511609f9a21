"""``lerobot-dextac-repair ROOT``: make a dataset whose recording was killed loadable again.

Keeps every completed episode (of ``lerobot-dextac-demos`` or of stock ``lerobot-record``, whose killed
session leaves a data file without its footer and no episode metadata), moves every file it replaces
or drops into ``ROOT/.repair/`` (nothing is deleted), rewrites the totals and stats, and reports what
it rebuilt and dropped. Then ``lerobot-record --resume=true`` or ``lerobot-dextac-demos --resume=true``
continues the dataset. See :mod:`lerobot_dextac.datasets.repair`.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    from lerobot_dextac.datasets.repair import repair_dataset

    p = argparse.ArgumentParser(prog="lerobot-dextac-repair", description=__doc__.split("\n\n")[0])
    p.add_argument("root", help="dataset root (the folder holding meta/ and data/)")
    p.add_argument("--repo-id", default="local/dextac", help="repo id to open it with after the repair")
    p.add_argument("--no-check", action="store_true", help="skip loading it and the integrity check afterwards")
    args = p.parse_args(argv)
    try:
        report = repair_dataset(args.root)
    except (FileNotFoundError, RuntimeError) as err:
        print(f"lerobot-dextac-repair: {err}", file=sys.stderr)
        return 1
    if not args.no_check and report["episodes"]:
        from lerobot_dextac.datasets.integrity import check_dataset

        rep = check_dataset(args.root, args.repo_id)
        report["integrity_ok"] = rep.ok
        report["integrity_failures"] = rep.failures
    print(json.dumps(report, indent=1))
    if report["dropped_episodes"]:
        print(f"dropped unfinished episode(s) {report['dropped_episodes']}; kept {report['episodes']} "
              f"({report['frames']} frames)", file=sys.stderr)
    return 0 if report.get("integrity_ok", True) else 1


if __name__ == "__main__":
    sys.exit(main())
