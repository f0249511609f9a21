"""Arguments shared by the simulation scripts that run episodes per syringe size and seed."""

from __future__ import annotations

import argparse
import os


def add_size_seed_workers_args(p: argparse.ArgumentParser, seeds: int, first_seed_help: str, json_help: str) -> None:
    """``--sizes``, ``--seeds``, ``--first-seed``, ``--workers`` and ``--json``."""
    from lerobot_dextac.sim.syringe import SIZES_ML

    p.add_argument(
        "--sizes", type=int, nargs="+", default=list(SIZES_ML), help=f"syringe sizes in mL, of {list(SIZES_ML)}"
    )
    p.add_argument("--seeds", type=int, default=seeds, help="number of seeds per size")
    p.add_argument("--first-seed", type=int, default=0, help=first_seed_help)
    p.add_argument("--workers", type=int, default=min(2, os.cpu_count() or 1), help="worker processes")
    p.add_argument("--json", type=str, default=None, help=json_help)


def check_sizes(p: argparse.ArgumentParser, sizes: list[int]) -> None:
    """Exit with a message naming the unknown sizes and the allowed ones."""
    from lerobot_dextac.sim.syringe import SIZES_ML

    bad = [s for s in sizes if s not in SIZES_ML]
    if bad:
        p.error(f"unknown syringe size(s) {bad}; allowed: {list(SIZES_ML)}")
