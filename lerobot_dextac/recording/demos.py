"""Recording scripted hand-by-hand demonstrations on the simulated hand as a LeRobotDataset v3, as fast as
the simulation runs: the engine behind ``lerobot-dextac-demos`` (:mod:`lerobot_dextac.scripts.demos`), the
benches and the experiments. It drives the very same ``gex_dextac`` robot and ``gex_kinesthetic``
teleoperator that lerobot-record uses, in the same order (get_observation -> get_action -> send_action),
builds frames with LeRobot's ``build_dataset_frame`` and adds the marker clouds and CoP validity flags.
``record_size_in_parallel`` splits a size's seeds over processes (this command, one dataset per seed range)
and merges them in seed order with LeRobot's ``aggregate_datasets``.
"""

from __future__ import annotations

import contextlib
import dataclasses
import json
import logging
import shutil
import signal
import subprocess
import sys
import threading
import time
import uuid
from dataclasses import dataclass, field
from pathlib import Path

from lerobot.configs.dataset import DatasetRecordConfig
from lerobot.configs.video import RGBEncoderConfig

from lerobot_dextac.datasets.schema import (
    BIOTIP_META,
    EPISODES_META,
    cop_valid_flags,
    encode_marker_cloud,
    read_episode_log,
    write_biotip_meta,
)
from lerobot_dextac.features import (
    COP_VALID_KEY,
    DEFAULT_IMAGE_HW,
    FINGERS,
    FPS,
    marker_cloud_key,
    marker_valid_key,
)
from lerobot_dextac.lerobot_compat import fast_episode_writes
from lerobot_dextac.task_settings import check_sizes

logger = logging.getLogger("lerobot_dextac.demos")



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


def teaching_rig(size_ml: int, seed: int, start: str, image_hw: tuple[int, int]):
    """The unconnected ``gex_dextac`` robot (simulated, teaching mode) and ``gex_kinesthetic`` teacher of one
    recording, sharing a private world (never shared with another robot in this process)."""
    from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
    from lerobot_dextac.robots.gex_dextac.gex_dextac import GexDextac
    from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig
    from lerobot_dextac.teleoperators.gex_kinesthetic.gex_kinesthetic import GexKinesthetic

    world_id = f"demos-{uuid.uuid4().hex[:8]}"
    robot = GexDextac(GexDextacConfig(world_id=world_id, syringe_ml=size_ml, seed=seed, start=start,
                                      fixed_camera_hw=image_hw, tactile_hw=image_hw, mode="teaching",
                                      dataset_markers=False, log_markers=False))  # the clouds: written below
    return robot, GexKinesthetic(GexKinestheticConfig(world_id=world_id))


def demo_frames(robot, teleop, max_frames: int | None = None):
    """One demonstration, in lerobot-record's order per frame (get_observation -> get_action ->
    send_action): yields (observation, action, marker clouds in mm per finger) until the
    demonstration's outcome is decided or after ``max_frames``."""
    n = 0
    while True:
        obs = robot.get_observation()
        clouds = {f: robot.last_state.fingertips[f].markers_mm for f in FINGERS}
        action = teleop.get_action()
        robot.send_action(action)
        yield obs, action, clouds
        n += 1
        if robot.backend.demo_finished() or (max_frames is not None and n >= max_frames):
            return


# What the demos' sidecar log keeps of each demonstration's outcome record.
EPISODE_LOG_OUTCOME_KEYS = ("outcome", "reason", "plunger_fraction", "physics_version", "barrel_slip_mm")


def _open_dataset(root: Path, repo_id: str, features: dict, resume: bool, use_videos: bool,
                  image_writer_threads: int, writer: dict):
    """A new LeRobotDataset at ``root``, or (``resume``) the DexTac dataset already there; anything else at
    ``root`` is an error raised before anything is written."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.schema import check_root

    exists = check_root(root, features)
    if exists and not resume:
        raise FileExistsError(f"dataset root {str(root)!r} already holds a DexTac dataset; pass --resume to append "
                              "to it or choose a new --root")
    if exists:
        return LeRobotDataset.resume(repo_id, root=root, image_writer_threads=image_writer_threads, **writer)
    if root.is_dir():
        root.rmdir()  # empty folder: LeRobot's create wants to make it itself
    return LeRobotDataset.create(repo_id, FPS, features, root=root, robot_type="gex_dextac", use_videos=use_videos,
                                 image_writer_threads=image_writer_threads, **writer)


def _dataset_frame(features: dict, obs: dict, action: dict, clouds: dict, refs: dict, task: str) -> dict:
    """One dataset frame: LeRobot's ``build_dataset_frame`` of the observation and action, plus the marker
    clouds (int16 displacements and masks) and the CoP validity flags."""
    from lerobot.utils.constants import ACTION, OBS_STATE, OBS_STR
    from lerobot.utils.feature_utils import build_dataset_frame

    frame = {**build_dataset_frame(features, obs, prefix=OBS_STR),
             **build_dataset_frame(features, action, prefix=ACTION), "task": task}
    for f in FINGERS:
        frame[marker_cloud_key(f)], frame[marker_valid_key(f)] = encode_marker_cloud(clouds[f], refs[f])
    frame[COP_VALID_KEY] = cop_valid_flags(frame[OBS_STATE])
    return frame


def _save_episode(dataset, root: Path, repo_id: str, entry: dict, image_writer_threads: int, writer: dict):
    """Save the episode, close its files and reopen the dataset (returned): a crash from here on (kill -9, a
    power cut) cannot take this episode with it, about 0.1 s per episode. Then its line in the sidecar log."""
    from lerobot.datasets import LeRobotDataset

    dataset.save_episode()
    dataset.finalize()
    dataset = LeRobotDataset.resume(repo_id, root=root, image_writer_threads=image_writer_threads, **writer)
    with open(root / EPISODES_META, "a") as fh:
        fh.write(json.dumps(entry) + "\n")
    return dataset


@fast_episode_writes()  # LeRobot's writer without its per-episode metadata overheads (lerobot_compat)
def record_size(size_ml: int, episodes: int, root: str | Path, repo_id: str, start: str = "open",
                image_hw: tuple[int, int] = DEFAULT_IMAGE_HW, seed: int = 0, use_videos: bool = False,
                resume: bool = False, max_frames: int | None = None, image_writer_threads: int = 0,
                verbose: bool = False, rgb_encoder=None, task: str | None = None, streaming_encoding: bool = False,
                encoder_threads: int | None = None) -> dict:
    """Record ``episodes`` demonstrations of one syringe size into ``root``. Returns a summary dict.

    ``max_frames`` caps each episode (tests); by default an episode ends when the demonstration's outcome
    is decided or after 15 s of simulated time. With ``resume`` an existing dataset of the same schema
    gets the new episodes appended (seeds continue after its last episode); any other existing content
    at ``root`` is an error and stays untouched.
    """
    from lerobot_dextac.datasets.card import write_card
    from lerobot_dextac.datasets.schema import dataset_features

    root = Path(root)
    features = dataset_features(image_hw, image_hw, use_videos=use_videos, markers=True)
    # LeRobot's video writer settings (lerobot-record's --dataset.rgb_encoder.*, streaming_encoding, ...)
    writer = {"rgb_encoder": rgb_encoder, "streaming_encoding": bool(streaming_encoding and use_videos),
              "encoder_threads": encoder_threads}
    dataset = _open_dataset(root, repo_id, features, resume, use_videos, image_writer_threads, writer)
    first = dataset.meta.total_episodes
    robot, teleop = teaching_rig(size_ml, seed + first, start, image_hw)
    log = read_episode_log(root)
    task = task or task_text(size_ml)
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
            for obs, action, clouds in demo_frames(robot, teleop, max_frames):
                dataset.add_frame(_dataset_frame(dataset.features, obs, action, clouds, refs, task))
                n += 1
            outcome = backend.sim.monitor.result().to_dict()
            entry = {"episode_index": first + k, "syringe_ml": size_ml, "seed": backend.seed, "start": start,
                     "frames": n, **{key: outcome[key] for key in EPISODE_LOG_OUTCOME_KEYS}}
            with _ctrl_c_after():
                dataset = _save_episode(dataset, root, repo_id, entry, image_writer_threads, writer)
                frames_total += n
                log.append(entry)
            if verbose:
                tqdm.write(
                    f"{size_ml} mL episode {first + k}: seed {backend.seed}, {n} frames, {outcome['outcome']} "
                    f"({time.perf_counter() - t0:.1f} s)"
                )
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
    return {
        "size_ml": size_ml,
        "root": str(root),
        "repo_id": repo_id,
        "episodes": episodes,
        "frames": frames_total,
        "seconds": round(elapsed, 2),
        "episodes_per_s": round(episodes / max(elapsed, 1e-9), 3),
        "outcomes": {o: sum(e["outcome"] == o for e in log[-episodes:]) for o in ("success", "partial", "failure")},
    }


def record_size_in_parallel(cfg: DemosConfig, size_ml: int, workers: int) -> dict:
    """One size of ``cfg`` over ``workers`` processes, each this command on its own contiguous seed range
    (``cfg`` with the part's root, episode count and first seed), then one dataset at the size's root:
    LeRobot's ``aggregate_datasets`` of the parts, the sidecar log concatenated in seed order (episode
    indices shifted), the BioTip sidecar (the same in every part) copied."""
    import draccus

    from lerobot_dextac.datasets.card import write_card
    from lerobot_dextac.lerobot_compat import aggregate_datasets  # LeRobot's, arrays kept (see there)
    from lerobot_dextac.seed_ranges import split_seeds

    repo_id, root, task = cfg.target(size_ml)
    episodes = cfg.dataset.num_episodes
    if root.exists() and any(root.iterdir()):
        raise FileExistsError(
            f"dataset root {str(root)!r} is not empty; --workers writes a new dataset (--resume appends in one process)"
        )
    parts_dir = root.parent / f".{root.name}.parts"
    if parts_dir.exists():
        raise FileExistsError(f"{parts_dir} holds the parts of an earlier parallel run: merge or remove it first")
    parts_dir.mkdir(parents=True)
    t0 = time.perf_counter()
    procs, part_roots = [], []
    for i, (first, n) in enumerate(split_seeds(cfg.seed, episodes, workers)):
        part = parts_dir / f"part{i}"
        part_cfg = dataclasses.replace(
            cfg,
            sizes=[size_ml],
            seed=first,
            workers=1,
            resume=False,
            dataset=dataclasses.replace(
                cfg.dataset, repo_id=repo_id, root=str(part), num_episodes=n, single_task=task, push_to_hub=False
            ),
        )  # the merged dataset is pushed
        cfg_path = parts_dir / f"part{i}.yaml"
        with open(cfg_path, "w") as fh:
            draccus.dump(part_cfg, fh)
        cmd = [sys.executable, "-m", "lerobot_dextac.scripts.demos", f"--config_path={cfg_path}"]
        procs.append(subprocess.Popen(cmd, stdout=subprocess.DEVNULL))
        part_roots.append(part)
    try:
        codes = [p.wait() for p in procs]
    except BaseException:
        for p in procs:  # Ctrl-C reached them too: each saves what it has and stops
            p.wait()
        logger.error("stopped: the parts recorded so far are complete datasets in %s", parts_dir)
        raise
    if any(codes):
        raise RuntimeError(
            f"a demos process failed (exit codes {codes}); its part is in {parts_dir} "
            "(each part loads as it is or after `lerobot-dextac-repair --root=PART`)"
        )
    # concatenate_data=False: LeRobot 0.6.1 packs parquet shards with pandas.concat, which fails on the
    # (415, 3) marker arrays; one parquet per source file is the same dataset.
    aggregate_datasets([repo_id] * len(part_roots), repo_id, roots=part_roots, aggr_root=root, concatenate_data=False)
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
    return {
        "size_ml": size_ml,
        "root": str(root),
        "repo_id": repo_id,
        "episodes": episodes,
        "frames": sum(e["frames"] for e in log),
        "workers": len(procs),
        "seconds": round(elapsed, 2),
        "episodes_per_s": round(episodes / max(elapsed, 1e-9), 3),
        "outcomes": {o: sum(e["outcome"] == o for e in log) for o in ("success", "partial", "failure")},
    }


@dataclass
class DemosVideoEncoderConfig(RGBEncoderConfig):
    """LeRobot's AV1 encoder settings with a keyframe every 10 frames (LeRobot's default GOP is 2): 0.13x the
    bytes of PNG (0.097x of PNG with the former float32 clouds) with the marker dots kept
    (``lerobot-dextac-bench --storage=true``, docs/recording.md). A class
    default, not a default_factory: draccus rebuilds a nested config from its class when one key is set."""

    g: int | None = 10


@dataclass
class DemosDatasetConfig(DatasetRecordConfig):
    """LeRobot's ``--dataset.*`` of lerobot-record, with the demos' defaults. ``{size}`` in ``repo_id``,
    ``root`` and ``single_task`` is the syringe size in mL (one dataset per size)."""

    repo_id: str = "local/dextac_{size}ml"
    # "" = "Grasp the {size} mL syringe and push its plunger to the stop"
    single_task: str = ""
    # The dataset folder (as lerobot-record's); None: $HF_LEROBOT_HOME/<repo_id>.
    root: str | Path | None = None
    num_episodes: int = 30
    # Cap on each demonstration (it ends earlier once its outcome is decided).
    episode_time_s: int | float = 15
    reset_time_s: int | float = 0  # the simulated hand resets at once
    video: bool = True  # as lerobot-record; false: PNG images inside the parquet files (lossless, ~3x larger)
    rgb_encoder: DemosVideoEncoderConfig = field(default_factory=DemosVideoEncoderConfig)  # AV1, crf 30, GOP 10
    push_to_hub: bool = False
    # Encode while the simulation runs (LeRobot's encoder threads), not after each demonstration: the same
    # frames, 12.3 s instead of 15.5 s for 3 demonstrations here (docs/recording.md).
    streaming_encoding: bool = True
    # One SVT-AV1 thread per camera stream (LeRobot: the codec decides): seven streams with several threads
    # each crowd out the simulation on 2 cores. The same bytes, 1.4x faster here (docs/recording.md).
    encoder_threads: int | None = 1
    num_image_writer_threads_per_camera: int = 0  # in the record loop's thread: no faster with threads on 2 cores


@dataclass
class DemosConfig:
    dataset: DemosDatasetConfig = field(default_factory=DemosDatasetConfig)
    sizes: list[int] = field(default_factory=lambda: [30])  # syringe sizes in mL, one dataset each
    start: str = "open"  # "open" (Experiment A) or "grasped" (Experiment B)
    image_hw: tuple[int, int] = DEFAULT_IMAGE_HW  # (height, width) of every camera image, px
    seed: int = 0  # seed of the first demonstration (demonstration k uses seed + k)
    resume: bool = False  # append to existing datasets of the same schema
    max_frames: int | None = None  # cap on frames per demonstration (quick tests)
    workers: int = 1  # processes per size, each on its own seed range, merged in seed order (one per core)

    def validate(self) -> None:
        d = self.dataset
        check_sizes(self.sizes)
        if self.start not in ("open", "grasped"):
            raise ValueError(f"start must be 'open' or 'grasped', got {self.start!r}")
        if d.num_episodes < 1:
            raise ValueError(f"--dataset.num_episodes must be >= 1, got {d.num_episodes}")
        if d.fps != FPS:
            raise ValueError(f"--dataset.fps must be {FPS} (one simulated control step per frame), got {d.fps}")
        if not d.episode_time_s > 0:
            raise ValueError(f"--dataset.episode_time_s must be > 0, got {d.episode_time_s}")
        if self.workers < 1:
            raise ValueError(f"--workers must be >= 1, got {self.workers}")
        if self.workers > 1 and self.resume:
            raise ValueError("--workers writes new datasets; --resume appends in one process")
        if len(self.sizes) > 1:
            for name in ("repo_id", "root"):
                value = getattr(d, name)
                if value is not None and "{size}" not in str(value):
                    raise ValueError(
                        f"--dataset.{name} must contain {{size}} when several --sizes are given, got {value!r}"
                    )

    def target(self, size: int) -> tuple[str, Path, str]:
        """(repo_id, root, task) of one size."""
        from lerobot.utils.constants import HF_LEROBOT_HOME

        d = self.dataset
        repo_id = d.repo_id.format(size=size)
        root = Path(str(d.root).format(size=size)) if d.root is not None else HF_LEROBOT_HOME / repo_id
        return repo_id, root, d.single_task.format(size=size) if d.single_task else task_text(size)

    def max_frames_per_demo(self) -> int:
        cap = int(round(self.dataset.episode_time_s * FPS))
        return min(cap, self.max_frames) if self.max_frames else cap


def parse_config(argv: list[str] | None) -> DemosConfig:
    """draccus, as LeRobot's CLIs: ``--dataset.root=...``, nested keys, ``--config_path=file.yaml``."""
    import draccus

    args = list(sys.argv[1:] if argv is None else argv)
    config_path = None
    for a in list(args):
        if a.startswith("--config_path="):
            config_path = a.split("=", 1)[1]
            args.remove(a)
    cfg = draccus.parse(DemosConfig, config_path=config_path, args=args)
    cfg.validate()
    return cfg
