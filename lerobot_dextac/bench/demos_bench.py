"""``lerobot-dextac-bench --demos=true``: how fast ``lerobot-dextac-demos`` records, against its baselines.

The same demonstrations (30 mL, open start, deterministic per seed) are recorded in one process with
each storage (PNG in parquet, and the default: AV1 GOP 10 encoded while the simulation runs), once
as ``lerobot-dextac-demos`` ships and once with LeRobot's defaults (``*_lerobot_defaults``: its writer
as it is, ``record_size`` without ``lerobot_compat.fast_episode_writes``, and its encoder threads).
The simulation alone (the same robot, teacher and marker clouds with nothing written) bounds them all.
Real-time factor = simulated seconds / wall seconds, the robot's connect and the dataset's creation
included: what a user waits for.

The ceiling of each setting is the lower of two bounds: its CPU time (this process, encoder threads
included) spread perfectly over every core this process may use, and the simulation alone, which
makes one frame after another on one thread. A target above the ceiling needs less work per frame,
not better scheduling.
"""

from __future__ import annotations

import os
import resource
import shutil
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

from lerobot_dextac.bench import check_at_least

TARGET_REAL_TIME_FACTOR = 5.0
MAX_FRAMES = 15 * 30  # lerobot-dextac-demos' default cap (--dataset.episode_time_s=15 at 30 Hz)


@dataclass
class DemosBenchOptions:
    """What ``--demos=true`` records per setting (``--demos_options.*``)."""

    # Demonstrations recorded per setting (30 mL, open start; deterministic per seed: the same frames in each).
    num_episodes: int = 3
    # Seed of the first demonstration (figures: >= 1000).
    first_seed: int = 1000
    # Cap on frames per demonstration, at 30 Hz (default: lerobot-dextac-demos' 15 s; smaller for quick checks).
    max_frames: int = MAX_FRAMES

    def __post_init__(self) -> None:
        check_at_least("demos_options.num_episodes", self.num_episodes, 1)
        check_at_least("demos_options.first_seed", self.first_seed, 0)
        check_at_least("demos_options.max_frames", self.max_frames, 1)


def _simulation_only(episodes: int, seed: int, image_hw, max_frames: int) -> int:
    """The recording loop with nothing written: frames simulated."""
    from lerobot_dextac.recording.demos import demo_frames, teaching_rig

    robot, teleop = teaching_rig(30, seed, "open", image_hw)
    frames = 0
    teleop.connect()
    robot.connect()
    try:
        for k in range(episodes):
            if k > 0:
                robot.backend.next_demo()
            frames += sum(1 for _ in demo_frames(robot, teleop, max_frames=max_frames))
    finally:
        robot.disconnect()
        teleop.disconnect()
    return frames


def _cpu_s() -> float:
    """CPU seconds of this process (every thread) and its finished children."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_demos_bench(options: DemosBenchOptions) -> dict:
    from lerobot_dextac.features import DEFAULT_IMAGE_HW, FPS
    from lerobot_dextac.recording.demos import DemosDatasetConfig, DemosVideoEncoderConfig, record_size

    n, seed = options.num_episodes, options.first_seed
    out: dict = {"demos.setup": f"{n} demonstrations per setting, 30 mL, seeds {seed}-{seed + n - 1}, "
                 f"{DEFAULT_IMAGE_HW[0]}x{DEFAULT_IMAGE_HW[1]}, one process",
                 "demos.load_avg_1min_before": round(os.getloadavg()[0], 2)}
    video = dict(use_videos=True, streaming_encoding=True, rgb_encoder=DemosVideoEncoderConfig())
    settings = {
        # lerobot-dextac-demos' default storage and encoder threads
        "video": (record_size, {**video, "encoder_threads": DemosDatasetConfig.encoder_threads}),
        "video_lerobot_defaults": (record_size.__wrapped__, {**video, "encoder_threads": None}),
        "png": (record_size, {"use_videos": False}),
        "png_lerobot_defaults": (record_size.__wrapped__, {"use_videos": False}),
    }
    tmp = Path(tempfile.mkdtemp(prefix="dextac_demos_bench_"))
    frames = {}
    try:
        t0, c0 = time.perf_counter(), _cpu_s()
        frames["simulation_only"] = _simulation_only(n, seed, DEFAULT_IMAGE_HW, options.max_frames)
        out["demos.simulation_only.wall_s"] = time.perf_counter() - t0
        out["demos.simulation_only.cpu_s"] = _cpu_s() - c0
        for name, (record, kwargs) in settings.items():
            t0, c0 = time.perf_counter(), _cpu_s()
            summary = record(30, n, tmp / name, f"local/bench_{name}", seed=seed, image_hw=DEFAULT_IMAGE_HW,
                             max_frames=options.max_frames, **kwargs)
            out[f"demos.{name}.wall_s"] = time.perf_counter() - t0
            out[f"demos.{name}.cpu_s"] = _cpu_s() - c0
            frames[name] = summary["frames"]
            shutil.rmtree(tmp / name)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    if len(set(frames.values())) != 1:
        raise RuntimeError(f"the settings recorded different demonstrations (frames {frames})")
    sim_s = frames["simulation_only"] / FPS
    out["demos.frames"] = frames["simulation_only"]
    out["demos.simulated_s"] = round(sim_s, 2)
    cores = len(os.sched_getaffinity(0))
    out["demos.cores"] = cores
    for name in ("simulation_only", *settings):
        out[f"demos.{name}.real_time_factor"] = sim_s / out[f"demos.{name}.wall_s"]
        out[f"demos.{name}.cpu_ms_per_frame"] = 1000.0 * out[f"demos.{name}.cpu_s"] / out["demos.frames"]
    for name in ("simulation_only", *settings):
        all_cores = cores * sim_s / out[f"demos.{name}.cpu_s"]
        out[f"demos.{name}.ceiling_real_time_factor"] = min(all_cores, out["demos.simulation_only.real_time_factor"])
    for name in ("video", "png"):
        out[f"demos.{name}.speedup_vs_lerobot_defaults"] = (out[f"demos.{name}_lerobot_defaults.wall_s"]
                                                         / out[f"demos.{name}.wall_s"])
        out[f"demos.{name}.target_5x_met"] = out[f"demos.{name}.real_time_factor"] >= TARGET_REAL_TIME_FACTOR
        out[f"demos.{name}.target_5x_reachable"] = (out[f"demos.{name}.ceiling_real_time_factor"]
                                                    >= TARGET_REAL_TIME_FACTOR)
    out["demos.load_avg_1min_after"] = round(os.getloadavg()[0], 2)
    return out
