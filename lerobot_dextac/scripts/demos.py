"""``lerobot-dextac-demos``: scripted hand-by-hand demonstrations on the simulated hand, written as a
LeRobotDataset v3 as fast as the simulation runs (no 30 Hz wall-clock wait).

It drives the very same ``gex_dextac`` robot and ``gex_kinesthetic`` teleoperator that lerobot-record
uses, in the same order (get_observation -> get_action -> send_action), and builds frames with LeRobot's
``build_dataset_frame``, so the columns are those of a lerobot-record dataset plus the three (415, 3)
marker clouds ``observation.tactile.<finger>_markers_mm``. One dataset per syringe size:
``<root>/<repo name>`` with repo id ``local/dextac_{size}ml`` by default.

Example: lerobot-dextac-demos --sizes 30 50 60 --episodes 30 --root data/demos

``--workers N`` splits each size's seeds into N contiguous ranges, records each range in its own
process (this command itself, one dataset per range) and merges them in seed order with LeRobot's
``aggregate_datasets``. Demonstrations are deterministic per seed, so the merged dataset holds the same
frames as one process would have written.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import logging
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from pathlib import Path

from lerobot_dextac.datasets.schema import (
    BIOTIP_META,
    EPISODES_META,
    encode_marker_cloud,
    read_episode_log,
    write_biotip_meta,
)
from lerobot_dextac.features import (
    DEFAULT_IMAGE_HW,
    FINGERS,
    FPS,
    marker_cloud_key,
    marker_valid_key,
)

logger = logging.getLogger("lerobot_dextac.demos")
SIZES = (20, 30, 50, 60)


@contextlib.contextmanager
def _ctrl_c_after():
    """Hold a Ctrl-C (SIGINT) until the block is done, then raise it: an episode's save is never cut in
    half by the person stopping the recording (a kill -9 can be; lerobot-dextac-repair handles that)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    pressed = []
    previous = signal.signal(signal.SIGINT, lambda *_: pressed.append(True))
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)
    if pressed:
        raise KeyboardInterrupt


def task_text(size_ml: int) -> str:
    return f"Grasp the {size_ml} mL syringe and push its plunger to the stop"


def record_size(size_ml: int, episodes: int, root: str | Path, repo_id: str, start: str = "open",
                image_hw: tuple[int, int] = DEFAULT_IMAGE_HW, seed: int = 0, use_videos: bool = False,
                resume: bool = False, max_frames: int | None = None, image_writer_threads: int = 0,
                verbose: bool = False) -> dict:
    """Record ``episodes`` demonstrations of one syringe size into ``root``. Returns a summary dict.

    ``max_frames`` caps each episode (tests); by default an episode ends when the demonstration's outcome
    is decided or after 15 s of simulated time. With ``resume`` an existing dataset of the same schema
    gets the new episodes appended (seeds continue after its last episode); any other existing content
    at ``root`` is an error and stays untouched.
    """
    from lerobot.datasets import LeRobotDataset
    from lerobot.utils.constants import ACTION, OBS_STR
    from lerobot.utils.feature_utils import build_dataset_frame

    from lerobot_dextac.datasets.card import write_card
    from lerobot_dextac.datasets.schema import check_root, dataset_features
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac
    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import (
        GexKinestheticConfig,
    )
    from lerobot_dextac.teleoperators.gex_kinesthetic.gex_kinesthetic import (
        GexKinesthetic,
    )

    root = Path(root)
    features = dataset_features(image_hw, image_hw, use_videos=use_videos, markers=True)
    exists = check_root(root, features)  # raises before anything is written when root holds something else
    if exists and not resume:
        raise FileExistsError(f"dataset root {str(root)!r} already holds a DexTac dataset; pass --resume to append "
                              "to it or choose a new --root")
    if exists:
        dataset = LeRobotDataset.resume(repo_id, root=root, image_writer_threads=image_writer_threads)
    else:
        if root.is_dir():
            root.rmdir()  # empty folder: LeRobot's create wants to make it itself
        dataset = LeRobotDataset.create(repo_id, FPS, features, root=root, robot_type="gex_dextac",
                                        use_videos=use_videos, image_writer_threads=image_writer_threads)
    first = dataset.meta.total_episodes
    world_id = f"demos-{uuid.uuid4().hex[:8]}"  # private world: never shared with another robot in-process
    robot = GexDextac(GexDextacConfig(world_id=world_id, syringe_ml=size_ml, seed=seed + first, start=start,
                                      fixed_camera_hw=image_hw, tactile_hw=image_hw, mode="teaching",
                                      log_markers=False))  # the clouds go straight into the dataset here
    teleop = GexKinesthetic(GexKinestheticConfig(world_id=world_id))
    log = read_episode_log(root)
    task = task_text(size_ml)
    t0 = time.perf_counter()
    frames_total = 0
    try:
        teleop.connect()
        robot.connect()
        backend = robot.backend
        tactile = backend.tactile_parameters()
        refs = tactile["reference_mm"]
        if not (root / BIOTIP_META).is_file():
            write_biotip_meta(root, **tactile)
        from tqdm import tqdm

        for k in tqdm(range(episodes), desc=f"{size_ml} mL demos", unit="demo", disable=not verbose):
            if k > 0:
                backend.next_demo()
            n = 0
            while True:
                obs = robot.get_observation()
                clouds = {f: robot.last_state.fingertips[f].markers_mm for f in FINGERS}
                action = teleop.get_action()
                robot.send_action(action)
                frame = {**build_dataset_frame(dataset.features, obs, prefix=OBS_STR),
                         **build_dataset_frame(dataset.features, action, prefix=ACTION), "task": task}
                for f in FINGERS:
                    frame[marker_cloud_key(f)], frame[marker_valid_key(f)] = encode_marker_cloud(clouds[f], refs[f])
                dataset.add_frame(frame)
                n += 1
                if backend.demo_finished() or (max_frames is not None and n >= max_frames):
                    break
            outcome = backend.sim.monitor.result().to_dict()
            with _ctrl_c_after():
                dataset.save_episode()
                # Close the episode's files (parquet footers, metadata) and reopen: a crash from here on
                # (kill -9, power cut) cannot take this episode with it. Costs about 0.1 s per episode.
                dataset.finalize()
                dataset = LeRobotDataset.resume(repo_id, root=root, image_writer_threads=image_writer_threads)
                frames_total += n
                entry = {"episode_index": first + k, "syringe_ml": size_ml, "seed": backend.seed, "start": start,
                         "frames": n, **{key: outcome[key] for key in ("outcome", "reason", "plunger_fraction",
                                                                       "barrel_slip_mm")}}
                log.append(entry)
                with open(root / EPISODES_META, "a") as fh:
                    fh.write(json.dumps(entry) + "\n")
            if verbose:
                tqdm.write(f"{size_ml} mL episode {first + k}: seed {backend.seed}, {n} frames, {outcome['outcome']} "
                           f"({time.perf_counter() - t0:.1f} s)")
    except BaseException:
        # Keep every saved episode: drop only the unfinished one, then finalize below.
        if dataset.has_pending_frames():
            dataset.clear_episode_buffer()
        raise
    finally:
        dataset.finalize()
        robot.disconnect()
        teleop.disconnect()
    elapsed = time.perf_counter() - t0
    write_card(root, repo_id=repo_id, episodes=log)
    return {"size_ml": size_ml, "root": str(root), "repo_id": repo_id, "episodes": episodes, "frames": frames_total,
            "seconds": round(elapsed, 2), "episodes_per_s": round(episodes / max(elapsed, 1e-9), 3),
            "outcomes": {o: sum(e["outcome"] == o for e in log[-episodes:]) for o in ("success", "partial", "failure")}}


def record_size_in_parallel(size_ml: int, episodes: int, root: str | Path, repo_id: str, workers: int,
                            start: str = "open", image_hw: tuple[int, int] = DEFAULT_IMAGE_HW, seed: int = 0,
                            use_videos: bool = False, max_frames: int | None = None) -> dict:
    """:func:`record_size` over ``workers`` processes, each on its own contiguous seed range, then one
    dataset at ``root``: LeRobot's ``aggregate_datasets`` of the parts, the sidecar log concatenated in
    seed order (episode indices shifted), the BioTip sidecar (the same in every part) copied."""
    from lerobot.datasets.aggregate import aggregate_datasets

    from lerobot_dextac.datasets.card import write_card

    root = Path(root)
    if root.exists() and any(root.iterdir()):
        raise FileExistsError(f"dataset root {str(root)!r} is not empty; --workers writes a new dataset "
                              "(--resume appends in one process)")
    parts_dir = root.parent / f".{root.name}.parts"
    if parts_dir.exists():
        raise FileExistsError(f"{parts_dir} holds the parts of an earlier parallel run: merge or remove it first")
    counts = [episodes // workers + (i < episodes % workers) for i in range(workers)]
    t0 = time.perf_counter()
    procs, part_roots, first = [], [], seed
    for i, n in enumerate(c for c in counts if c):
        part = parts_dir / f"part{i}"
        cmd = [sys.executable, "-m", "lerobot_dextac.scripts.demos", "--sizes", str(size_ml), "--episodes", str(n),
               "--seed", str(first), "--root", str(part), "--repo-id", repo_id, "--start", start,
               "--image-hw", str(image_hw[0]), str(image_hw[1]),
               *(["--video"] if use_videos else []), *(["--max-frames", str(max_frames)] if max_frames else [])]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL))
        part_roots.append(part / repo_id.split("/")[-1])
        first += n
    try:
        codes = [p.wait() for p in procs]
    except BaseException:
        for p in procs:  # Ctrl-C reached them too: each saves what it has and stops
            p.wait()
        logger.error("stopped: the parts recorded so far are complete datasets in %s", parts_dir)
        raise
    if any(codes):
        raise RuntimeError(f"a demos process failed (exit codes {codes}); its part is in {parts_dir} "
                           "(each part loads as it is or after lerobot-dextac-repair)")
    # concatenate_data=False: LeRobot 0.6.1 packs parquet shards with pandas.concat, which fails on the
    # (415, 3) marker arrays; one parquet per source file is the same dataset.
    aggregate_datasets([repo_id] * len(part_roots), repo_id, roots=part_roots, aggr_root=root,
                       concatenate_data=False)
    log, offset = [], 0
    for part in part_roots:
        entries = read_episode_log(part)
        log += [{**e, "episode_index": e["episode_index"] + offset} for e in entries]
        offset += len(entries)
    (root / EPISODES_META).write_text("".join(json.dumps(e) + "\n" for e in log))
    biotip = {(part / BIOTIP_META).read_text() for part in part_roots}
    if len(biotip) != 1:
        raise RuntimeError(f"the parts in {parts_dir} were written with different BioTip parameters")
    (root / BIOTIP_META).write_text(biotip.pop())
    write_card(root, repo_id=repo_id, episodes=log)
    shutil.rmtree(parts_dir)
    elapsed = time.perf_counter() - t0
    return {"size_ml": size_ml, "root": str(root), "repo_id": repo_id, "episodes": episodes,
            "frames": sum(e["frames"] for e in log), "workers": len(procs), "seconds": round(elapsed, 2),
            "episodes_per_s": round(episodes / max(elapsed, 1e-9), 3),
            "outcomes": {o: sum(e["outcome"] == o for e in log) for o in ("success", "partial", "failure")}}


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="lerobot-dextac-demos", description=__doc__.split("\n\n")[0])
    p.add_argument("--sizes", type=int, nargs="+", default=[30], help=f"syringe sizes in mL, from {list(SIZES)}")
    p.add_argument("--episodes", type=int, default=30, help="episodes per size")
    p.add_argument("--root", required=True, help="folder; one dataset per size is written in <root>/<repo name>")
    p.add_argument("--repo-id", default="local/dextac_{size}ml", help="repo id template; {size} = syringe mL")
    p.add_argument("--start", choices=("open", "grasped"), default="open", help="Experiment A (open) or B (grasped)")
    p.add_argument("--image-hw", type=int, nargs=2, metavar=("H", "W"), default=list(DEFAULT_IMAGE_HW),
                   help="height and width of every camera image, pixels")
    p.add_argument("--seed", type=int, default=0, help="seed of the first episode (episode k uses seed + k)")
    p.add_argument("--video", action="store_true",
                   help="store images as AV1 videos (LeRobot's default) instead of PNG images in the parquet files")
    p.add_argument("--resume", action="store_true", help="append to existing datasets of the same schema")
    p.add_argument("--max-frames", type=int, default=None, help="cap on frames per episode (quick tests)")
    p.add_argument("--workers", type=int, default=1,
                   help="processes per size, each on its own seed range, merged in seed order (one per core)")
    return p


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    args = build_parser().parse_args(argv)
    init_logging()
    bad = [s for s in args.sizes if s not in SIZES]
    if bad:
        raise SystemExit(f"lerobot-dextac-demos: unknown syringe size(s) {bad} mL; allowed: {list(SIZES)}")
    if args.episodes < 1:
        raise SystemExit(f"lerobot-dextac-demos: --episodes must be >= 1, got {args.episodes}")
    if args.workers < 1:
        raise SystemExit(f"lerobot-dextac-demos: --workers must be >= 1, got {args.workers}")
    if args.workers > 1 and args.resume:
        raise SystemExit("lerobot-dextac-demos: --workers writes new datasets; --resume appends in one process")
    if "{size}" not in args.repo_id and len(args.sizes) > 1:
        raise SystemExit("lerobot-dextac-demos: --repo-id must contain {size} when several --sizes are given")
    summaries = []
    for size in args.sizes:
        repo_id = args.repo_id.format(size=size)
        root = Path(args.root) / repo_id.split("/")[-1]
        if args.workers > 1 and args.episodes > 1:
            summaries.append(record_size_in_parallel(
                size, args.episodes, root, repo_id, min(args.workers, args.episodes), start=args.start,
                image_hw=tuple(args.image_hw), seed=args.seed, use_videos=args.video, max_frames=args.max_frames))
        else:
            summaries.append(record_size(size, args.episodes, root, repo_id, start=args.start,
                                         image_hw=tuple(args.image_hw), seed=args.seed, use_videos=args.video,
                                         resume=args.resume, max_frames=args.max_frames, verbose=True))
        print(json.dumps(summaries[-1]), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
