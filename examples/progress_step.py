"""Run one step of ``make demo`` with its output in a log file, showing one progress bar (tqdm) instead.

    python examples/progress_step.py --label=LABEL --total=N --log=FILE (--count=REGEX | --last=REGEX |
        --lines=GLOB) -- COMMAND...

The bar counts what the step has finished, read once a second: ``--count`` the lines of the log matching REGEX
(one per demonstration), ``--last`` the number in the last match of REGEX's group (lerobot-train's ``step:N``),
``--lines`` the lines of the files matching GLOB (lerobot-eval's per-episode outcome records). On failure the
log's last 20 lines are printed and the command's exit code returned.
"""

from __future__ import annotations

import argparse
import glob
import re
import subprocess
import sys
import time
from pathlib import Path


def _done(args, log: Path) -> int:
    if args.lines:
        return sum(len(Path(f).read_text().splitlines()) for f in glob.glob(args.lines))
    text = log.read_text(errors="replace").replace("\r", "\n") if log.is_file() else ""
    if args.count:
        return len(re.findall(args.count, text, flags=re.M))
    found = re.findall(args.last, text)
    return int(found[-1]) if found else 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--label", required=True)
    p.add_argument("--total", type=int, required=True)
    p.add_argument("--log", type=Path, required=True)
    what = p.add_mutually_exclusive_group(required=True)
    what.add_argument("--count")
    what.add_argument("--last")
    what.add_argument("--lines")
    p.add_argument("command", nargs=argparse.REMAINDER)
    args = p.parse_args()
    cmd = args.command[1:] if args.command[:1] == ["--"] else args.command
    if not cmd:
        p.error("no command after --")
    from tqdm import tqdm

    with open(args.log, "w") as fh, tqdm(total=args.total, desc=f"   {args.label}", ncols=90,
                                          bar_format="{desc} {bar} {n_fmt}/{total_fmt} [{elapsed}]") as bar:
        proc = subprocess.Popen(cmd, stdout=fh, stderr=subprocess.STDOUT)
        while proc.poll() is None:
            time.sleep(1.0)
            bar.update(min(_done(args, args.log), args.total) - bar.n)
        if proc.returncode == 0:
            bar.update(args.total - bar.n)
    if proc.returncode != 0:
        print("\n".join(args.log.read_text(errors="replace").splitlines()[-20:]), file=sys.stderr)
    return proc.returncode


if __name__ == "__main__":
    sys.exit(main())
