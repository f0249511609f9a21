"""``lerobot-dextac-merge-eval --parts='[PART,...]' --output_dir=OUT``: one lerobot-eval result (LeRobot's
eval_info.json and the outcome records) from lerobot-eval runs over disjoint seed ranges, e.g. two
processes side by side:

    lerobot-eval ... --seed=1000 --eval.n_episodes=10 --output_dir=outputs/eval/part0 &
    lerobot-eval ... --seed=1010 --eval.n_episodes=10 --output_dir=outputs/eval/part1 &
    wait
    lerobot-dextac-merge-eval --parts='[outputs/eval/part0,outputs/eval/part1]' --output_dir=outputs/eval/all

See :mod:`lerobot_dextac.envs.eval_merge`.
"""

from __future__ import annotations

import json
import sys
from dataclasses import dataclass

from lerobot_dextac.scripts._args import parse_cli

PROG = "lerobot-dextac-merge-eval"


@dataclass
class MergeEvalConfig:
    """One lerobot-eval result from lerobot-eval runs over disjoint seed ranges."""

    # The lerobot-eval --output_dir folders to merge, one per seed range, e.g. --parts='[part0,part1]'.
    parts: list[str]
    # Folder for the merged eval_info.json and outcome records (one that holds an eval_info.json is refused).
    output_dir: str

    def __post_init__(self) -> None:
        if not self.parts or not all(self.parts):
            raise ValueError(f"--parts={self.parts} names no folder; give the lerobot-eval --output_dir "
                             "folders to merge, e.g. --parts='[part0,part1]'")
        if not self.output_dir:
            raise ValueError(f"--output_dir must name the new folder, got {self.output_dir!r}")


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    cfg = parse_cli(MergeEvalConfig, argv, PROG)
    from lerobot_dextac.envs.eval_merge import EvalMergeError, merge_eval_outputs

    try:
        info = merge_eval_outputs(cfg.parts, cfg.output_dir)
    except EvalMergeError as err:
        print(f"{PROG}: {err}", file=sys.stderr)
        return 1
    print(json.dumps({"overall": {k: v for k, v in info["overall"].items() if not k.endswith("video_paths")},
                      "parts": info["dextac_parts"]}, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
