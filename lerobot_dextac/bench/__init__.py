"""The sections of ``lerobot-dextac-bench``. Each module's ``*BenchOptions`` dataclass holds the
``--<section>_options.*`` flags of its section; lerobot_dextac/scripts/bench.py nests them."""

from __future__ import annotations


def check_at_least(flag: str, value: int | list[int], minimum: int, *, allow_empty: bool = False) -> None:
    """Raise a ValueError naming ``--flag``, its bad value and what is allowed: an int (or every int of a
    list, which must not be empty unless ``allow_empty``) at least ``minimum``."""
    values = value if isinstance(value, list) else [value]
    if not values and not allow_empty:
        raise ValueError(f"--{flag} needs at least one value, got {value}")
    if any(v < minimum for v in values):
        what = "every value of " if isinstance(value, list) else ""
        raise ValueError(f"{what}--{flag} must be >= {minimum}, got {value}")
