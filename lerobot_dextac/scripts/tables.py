"""The paper's outcome table (Table I of DexTac): per row (a policy or controller mode) and syringe size
the Failure/Partial/Success counts, then the row's success rate over all its episodes with its Wilson 95 %
interval. Shared by ``lerobot-dextac-check`` and ``lerobot-dextac-report`` so both print the same layout."""

from __future__ import annotations

from collections import Counter
from collections.abc import Mapping, Sequence

LABEL_WIDTH = 22


def label_width(labels, header: str = "") -> int:
    """Width of a table's label column: LABEL_WIDTH, or wider for long labels (2 spaces after)."""
    return max(LABEL_WIDTH, *(len(text) + 2 for text in (header, *labels)))


def fps_table(
    rows: Sequence[tuple[str, Mapping[int, Counter]]], sizes: Sequence[int], label_header: str = "mode"
) -> str:
    """``rows``: (label, {size_ml: Counter of outcome -> count}); ``sizes``: the columns, mL."""
    width = label_width([label for label, _ in rows], label_header)
    from lerobot_dextac.experiments.stats import wilson_interval

    head = f"{'success % [Wilson 95 %]':>26}"
    lines = [f"{label_header:<{width}}" + "".join(f"{f'{s} mL F/P/S':>16}" for s in sizes) + head]
    for label, per_size in rows:
        row, succ, total = f"{label:<{width}}", 0, 0
        for s in sizes:
            c = per_size.get(s, Counter())
            row += f"{c['failure']:>8}/{c['partial']}/{c['success']}".rjust(16)
            succ += c["success"]
            total += sum(c.values())
        lo, hi = wilson_interval(succ, total)
        lines.append(row + f"{100.0 * succ / max(total, 1):>11.1f} [{100 * lo:.1f}, {100 * hi:.1f}]")
    return "\n".join(lines)
