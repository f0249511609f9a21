"""``lerobot-dextac-viz``: one episode of a DexTac dataset in rerun, on LeRobot's own dataset viewer.

LeRobot's ``lerobot-dataset-viz`` logic (``visualize_dataset``: the seven cameras, ``action`` and ``state``
with their names, its blueprint) logs the episode; this adds what it cannot show, on the same timelines
(``frame_index``, ``timestamp``): per fingertip the 3-D marker cloud coloured by displacement magnitude
and the centre of pressure (``tactile/<finger>/markers``, ``tactile/<finger>/cop``), and force and CoP over
time (``force/<finger>`` N, ``cop/<finger>/x|y`` mm), with a blueprint that puts them beside LeRobot's views.

    lerobot-dextac-viz --root=DIR --episode_index=K                                # the rerun viewer (a display)
    lerobot-dextac-viz --root=DIR --episode_index=K --save=true --output_dir=OUT  # headless: OUT/<repo>_episode_K.rrd
    lerobot-dextac-viz --root=DIR --episode_index=K --mode=distant                # remote: open http://HOST:9090

The flags are those of ``lerobot-dataset-viz`` where they mean the same (``--repo_id``, ``--root``,
``--episode_index``, ``--save`` with ``--output_dir``, ``--mode``, ``--web_port``, ``--grpc_port``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from lerobot_dextac.features import FINGERS, marker_cloud_key, marker_valid_key
from lerobot_dextac.scripts._args import parse_cli
from lerobot_dextac.tactile.rerun_log import displacement_colors, log_fingertip  # noqa: F401 (re-exported)

PROG = "lerobot-dextac-viz"
TACTILE = "tactile"
MODES = ("local", "distant")


@dataclass
class VizConfig:
    """One episode of a DexTac dataset in rerun: LeRobot's dataset viewer plus marker clouds, CoP and force."""

    # Dataset root (the folder holding meta/ and data/), as lerobot-dataset-viz's --root.
    root: str
    # Repo id to open the dataset with, as lerobot-dataset-viz's --repo_id (a local dataset needs no real one).
    repo_id: str = "local/dextac"
    # Episode to show (0-based), as lerobot-dataset-viz's --episode_index.
    episode_index: int = 0
    # 'local': spawn the rerun viewer here (needs a display); 'distant': serve a web viewer for a remote browser.
    mode: str = "local"
    # Write the recording to --output_dir as <repo_id>_episode_<K>.rrd and exit (headless), as lerobot-dataset-viz.
    save: bool = False
    # Folder of the .rrd file that --save=true writes (as lerobot-dataset-viz's --output_dir).
    output_dir: str | None = None
    # TCP port of the web viewer page with --mode=distant (open http://HOST:PORT).
    web_port: int = 9090
    # TCP port the web viewer fetches the recording from with --mode=distant (rerun's gRPC server).
    grpc_port: int = 9876
    # Log the tactile entities (clouds, force, CoP) of every n-th frame only; 1 logs every frame.
    every: int = 1

    def __post_init__(self) -> None:
        if not self.root:
            raise ValueError(f"--root must name the dataset folder, got {self.root!r}")
        if self.episode_index < 0:
            raise ValueError(f"--episode_index must be >= 0, got {self.episode_index}")
        if self.mode not in MODES:
            raise ValueError(f"--mode={self.mode!r} is not one of {list(MODES)}")
        if self.save and not self.output_dir:
            raise ValueError(f"--save=true needs --output_dir (the folder of the .rrd file), got {self.output_dir!r}")
        if self.save and self.mode == "distant":
            raise ValueError("--save=true writes a file and exits, --mode=distant serves a viewer: choose one")
        for name in ("web_port", "grpc_port"):
            port = getattr(self, name)
            if not 1 <= port <= 65535:
                raise ValueError(f"--{name}={port} is not a TCP port (1..65535)")
        if self.web_port == self.grpc_port:
            raise ValueError(f"--web_port and --grpc_port are both {self.web_port}; they need two ports")
        if self.every < 1:
            raise ValueError(f"--every must be >= 1 (every n-th frame), got {self.every}")

    def rrd_path(self) -> Path | None:
        """The file --save=true writes: lerobot-dataset-viz's name, in --output_dir."""
        if not self.save:
            return None
        return Path(self.output_dir) / f"{self.repo_id.replace('/', '_')}_episode_{self.episode_index}.rrd"


def _blueprint(ds, has_markers: bool):
    """LeRobot's dataset blueprint, and beside it the fingertips and their force and CoP series."""
    import rerun.blueprint as rrb
    from lerobot.scripts.lerobot_dataset_viz import build_blueprint_from_dataset

    ours = [rrb.Spatial3DView(origin=f"{TACTILE}/{f}", name=f"{f} markers") for f in FINGERS] if has_markers else []
    ours += [rrb.TimeSeriesView(origin="force", name="force (N)"), rrb.TimeSeriesView(origin="cop", name="CoP (mm)")]
    return rrb.Blueprint(rrb.Horizontal(build_blueprint_from_dataset(ds).root_container, rrb.Grid(*ours)))


def log_episode(root: str | Path, episode: int, repo_id: str = "local/dextac", save: str | None = None,
                every: int = 1) -> dict:
    """Write one episode to an .rrd (``save``, or a temporary file whose path is returned)."""
    import rerun as rr
    from lerobot.datasets import LeRobotDataset, LeRobotDatasetMetadata
    from lerobot.scripts.lerobot_dataset_viz import visualize_dataset

    from lerobot_dextac.datasets.schema import decode_marker_cloud, read_biotip_meta, reference_clouds

    meta = LeRobotDatasetMetadata(repo_id, root=root)  # the episode count, without loading the frames
    if not 0 <= episode < meta.total_episodes:
        raise ValueError(
            f"episode {episode} not in {root} (it has {meta.total_episodes} episodes: 0..{meta.total_episodes - 1})"
        )
    ds = LeRobotDataset(repo_id, root=root, episodes=[episode])
    out_dir = Path(tempfile.mkdtemp(prefix="dextac_viz_"))
    rrd = Path(visualize_dataset(ds, episode, mode="local", save=True, output_dir=out_dir))  # LeRobot's part
    names = ds.meta.features["observation.state"]["names"]
    idx = {n: i for i, n in enumerate(names)}
    has_markers = all(marker_cloud_key(f) in ds.meta.features for f in FINGERS)
    refs = reference_clouds(read_biotip_meta(root))
    cols = ["frame_index", "timestamp", "observation.state"]
    if has_markers:
        cols += [k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))]
    table = ds.hf_dataset.select_columns(cols).with_format("numpy")  # numbers only: no image decoding again
    rows = range(0, len(table), max(1, every))
    from tqdm import tqdm

    for r in tqdm(rows, desc=f"episode {episode}: tactile to rerun", unit="frame"):
        item = table[r]
        rr.set_time("frame_index", sequence=int(item["frame_index"]))
        rr.set_time("timestamp", timestamp=float(item["timestamp"]))
        state = np.asarray(item["observation.state"])
        for f in FINGERS:
            force = float(state[idx[f"{f}.force_n"]])
            cop = (float(state[idx[f"{f}.cop_x_mm"]]), float(state[idx[f"{f}.cop_y_mm"]]))
            rr.log(f"force/{f}", rr.Scalars(force))
            rr.log(f"cop/{f}/x", rr.Scalars(cop[0]))
            rr.log(f"cop/{f}/y", rr.Scalars(cop[1]))
            if has_markers:
                cloud = decode_marker_cloud(item[marker_cloud_key(f)], item[marker_valid_key(f)], refs[f])
                log_fingertip(TACTILE, f, cloud, refs[f], force, cop)
    rr.send_blueprint(_blueprint(ds, has_markers))
    rr.disconnect()  # flush the file sink
    if save:
        Path(save).parent.mkdir(parents=True, exist_ok=True)
        shutil.move(str(rrd), save)
        shutil.rmtree(out_dir, ignore_errors=True)
        rrd = Path(save)
    return {"frames_logged": len(rows), "markers": has_markers, "cameras": len(ds.meta.camera_keys), "rrd": str(rrd)}


def _rerun_cli() -> str:
    cli = shutil.which("rerun", path=str(Path(sys.executable).parent)) or shutil.which("rerun")
    if cli is None:
        raise SystemExit(
            f"{PROG}: the `rerun` viewer is not installed next to this Python (pip install rerun-sdk)"
        )
    return cli


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    cfg = parse_cli(VizConfig, argv, PROG)
    from lerobot_dextac.extras import require

    require("rerun", "viz", PROG)
    save = cfg.rrd_path()
    try:
        out = log_episode(cfg.root, cfg.episode_index, cfg.repo_id, save=None if save is None else str(save),
                          every=cfg.every)
    except (ValueError, FileNotFoundError) as err:
        raise SystemExit(f"{PROG}: {err}") from None
    print(out, flush=True)
    if cfg.save:
        return 0
    cmd = [_rerun_cli(), out["rrd"]]
    if cfg.mode == "distant":  # rerun's own web viewer serving the recording; Ctrl-C stops it
        cmd += ["--serve-web", "--web-viewer-port", str(cfg.web_port), "--port", str(cfg.grpc_port)]
        print(
            f"web viewer: open http://HOST:{cfg.web_port}/?url=rerun%2Bhttp%3A%2F%2FHOST%3A{cfg.grpc_port}%2Fproxy "
            f"with HOST this machine's name (ports {cfg.web_port} and {cfg.grpc_port}); Ctrl-C stops",
            flush=True,
        )
    # Its own process group: `rerun` is a wrapper that starts the viewer binary, and both must stop with us.
    viewer = subprocess.Popen(cmd, start_new_session=True)

    def stop(*_):
        with contextlib.suppress(ProcessLookupError):
            os.killpg(viewer.pid, signal.SIGTERM)

    signal.signal(signal.SIGTERM, stop)
    try:
        return viewer.wait()
    except KeyboardInterrupt:
        stop()
        return viewer.wait()
    finally:
        shutil.rmtree(Path(out["rrd"]).parent, ignore_errors=True)  # the temporary recording


if __name__ == "__main__":
    raise SystemExit(main())
