"""Command-line parsing shared by the ``lerobot-dextac-*`` tools: draccus flags, as LeRobot's own CLIs
(``--root=DIR --repo_id=local/x --sizes='[30,50]' --report_only=true``), from one dataclass per tool
whose field comments are the help text."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field

from lerobot_dextac.cli_args import parse_cli as parse_draccus_cli
from lerobot_dextac.task_settings import SYRINGE_SIZES_ML as SIZES_ML
from lerobot_dextac.task_settings import check_sizes


def parse_cli[T](config_cls: type[T], argv: list[str] | None, prog: str) -> T:
    """The tool's config from its draccus flags, its 0.1.0 argparse flags still taken with a deprecation
    message this release (``_legacy_flags``)."""
    from lerobot_dextac.scripts._legacy_cli import rewrite_legacy_flags
    from lerobot_dextac.scripts._legacy_flags import LEGACY_FLAGS

    args = list(sys.argv[1:] if argv is None else argv)
    if prog in LEGACY_FLAGS:
        args = rewrite_legacy_flags(args, config_cls, LEGACY_FLAGS[prog], prog)
    return parse_draccus_cli(config_cls, args, prog)


def default_workers() -> int:
    return min(2, os.cpu_count() or 1)


@dataclass
class SizeSeedArgs:
    """The flags of the tools that run simulated episodes per syringe size and seed."""

    # Syringe sizes in mL, e.g. --sizes='[30,50]'; of 20, 30, 50, 60.
    sizes: list[int] = field(default_factory=lambda: list(SIZES_ML))
    # Number of seeds per size.
    seeds: int = 10
    # First seed (tuning: below 1000; figures: 1000 and up).
    first_seed: int = 0
    # Worker processes, each on a range of the seeds (same results).
    workers: int = field(default_factory=default_workers)
    # Also write every result to this JSON file.
    json: str | None = None

    def __post_init__(self) -> None:
        check_sizes(self.sizes, " in --sizes")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
