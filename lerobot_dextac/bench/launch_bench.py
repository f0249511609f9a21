"""``lerobot-dextac-bench --launch=true``: what starting one LeRobot command costs, as a fresh subprocess against
a fork of lerobot-dextac-experiments' preloaded server (:mod:`lerobot_dextac.experiments.launch`), in one run.

Each start runs ``lerobot-eval --help`` (LeRobot's imports, the plugin's discovery, the parser; nothing else),
``--launch_options.runs`` times each way, alternating; wall time from start to exit, median. The server's own
start (its imports, once per experiments run) is timed apart.
"""

from __future__ import annotations

import statistics
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from lerobot_dextac.bench import check_at_least


@dataclass
class LaunchBenchOptions:
    """How ``--launch`` times command starts (``--launch_options.*``)."""

    # Starts each way (subprocess, forkserver), alternating; the median is reported.
    runs: int = 3

    def __post_init__(self) -> None:
        check_at_least("launch_options.runs", self.runs, 1)


def run_launch_bench(options: LaunchBenchOptions | None = None) -> dict:
    from lerobot_dextac.experiments.launch import Launcher

    options = options or LaunchBenchOptions()
    cmd = [str(Path(sys.executable).parent / "lerobot-eval"), "--help"]
    launchers = {"subprocess": Launcher("subprocess"), "forkserver": Launcher("forkserver")}
    took: dict[str, list[float]] = {name: [] for name in launchers}
    with tempfile.TemporaryDirectory(prefix="dextac_launch_bench_") as tmp:
        log_path = Path(tmp) / "log.txt"

        def start(name: str) -> float:
            with open(log_path, "a") as log:
                t0 = time.perf_counter()
                rc = launchers[name].start(cmd, log).wait()
                wall = time.perf_counter() - t0
            if rc != 0:
                raise RuntimeError(f"{' '.join(cmd)} exited {rc} under --launch={name}: {log_path.read_text()[-2000:]}")
            return wall

        server_s = start("forkserver")  # the first fork also starts the server (its preloaded imports)
        for _ in range(options.runs):
            for name in launchers:
                took[name].append(start(name))
    out = {f"launch.{name}_s": statistics.median(v) for name, v in took.items()}
    out["launch.forkserver_first_start_s"] = server_s
    out["launch.forkserver_speedup"] = out["launch.subprocess_s"] / max(out["launch.forkserver_s"], 1e-9)
    return out
