"""``lerobot-dextac-merge-eval --output_dir OUT PART [PART ...]``: one lerobot-eval result (LeRobot's
eval_info.json and the outcome records) from lerobot-eval runs over disjoint seed ranges, e.g. two
processes side by side:

    lerobot-eval ... --seed=1000 --eval.n_episodes=10 --output_dir=outputs/eval/part0 &
    lerobot-eval ... --seed=1010 --eval.n_episodes=10 --output_dir=outputs/eval/part1 &
    wait
    lerobot-dextac-merge-eval --output_dir=outputs/eval/all outputs/eval/part0 outputs/eval/part1

See :mod:`lerobot_dextac.envs.eval_merge`.
"""

from __future__ import annotations

import argparse
import json
import sys


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    p = argparse.ArgumentParser(prog="lerobot-dextac-merge-eval", description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("parts", nargs="+", help="lerobot-eval --output_dir folders, one per seed range")
    p.add_argument("--output_dir", required=True, help="new folder for the merged eval_info.json and records")
    args = p.parse_args(argv)
    from lerobot_dextac.envs.eval_merge import EvalMergeError, merge_eval_outputs

    try:
        info = merge_eval_outputs(args.parts, args.output_dir)
    except EvalMergeError as err:
        print(f"lerobot-dextac-merge-eval: {err}", file=sys.stderr)
        return 1
    print(json.dumps({"overall": {k: v for k, v in info["overall"].items() if not k.endswith("video_paths")},
                      "parts": info["dextac_parts"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
