"""Command-line parsing shared by the ``lerobot-dextac-*`` tools: draccus flags, as LeRobot's own CLIs
(``--root=DIR --repo_id=local/x --sizes='[30,50]' --report_only=true``), from one dataclass per tool
whose field comments are the help text."""

from __future__ import annotations

import os
import sys
from dataclasses import dataclass, field
from typing import TypeVar

from lerobot_dextac.task_settings import SYRINGE_SIZES_ML as SIZES_ML

T = TypeVar("T")


def parse_cli(config_cls: type[T], argv: list[str] | None, prog: str) -> T:
    """``config_cls`` from ``argv`` (default: ``sys.argv[1:]``). A value the config's own checks refuse exits
    with the check's message, which names the bad value and what is allowed (draccus alone would only say
    that the class could not be built)."""
    import draccus
    from draccus.utils import DecodingError, ParsingError

    args = list(sys.argv[1:] if argv is None else argv)
    try:
        return draccus.parse(config_cls, args=args, prog=prog)
    except DecodingError as err:
        raise SystemExit(f"{prog}: {err}") from None
    except ParsingError as err:
        cause = err.__cause__ or err.__context__
        while cause is not None and not isinstance(cause, (ValueError, TypeError)):
            cause = cause.__cause__ or cause.__context__
        raise SystemExit(f"{prog}: {cause if cause is not None else err}") from None


def default_workers() -> int:
    return min(2, os.cpu_count() or 1)


def check_sizes(sizes: list[int]) -> None:
    """Raise a ValueError naming the unknown sizes and the allowed ones."""
    bad = [s for s in sizes if s not in SIZES_ML]
    if bad or not sizes:
        raise ValueError(f"unknown syringe size(s) {bad or sizes} in --sizes; allowed: {list(SIZES_ML)}")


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
        check_sizes(self.sizes)
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
