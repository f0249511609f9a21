"""``lerobot-dextac-viz``: one episode of a DexTac dataset in rerun, on LeRobot's own dataset viewer.

LeRobot's ``lerobot-dataset-viz`` logic (``visualize_dataset``: the seven cameras, ``action`` and ``state``
with their names, its blueprint) logs the episode; this adds what it cannot show, on the same timelines
(``frame_index``, ``timestamp``): per fingertip the 3-D marker cloud coloured by displacement magnitude
and the centre of pressure (``tactile/<finger>/markers``, ``tactile/<finger>/cop``), and force and CoP over
time (``force/<finger>`` N, ``cop/<finger>/x|y`` mm), with a blueprint that puts them beside LeRobot's views.

    lerobot-dextac-viz --root DIR --episode K                 # opens the rerun viewer (needs a display)
    lerobot-dextac-viz --root DIR --episode K --save out.rrd  # headless: a recording file
    lerobot-dextac-viz --root DIR --episode K --web           # a remote machine: open http://HOST:9090
"""

from __future__ import annotations

import argparse
import contextlib
import os
import shutil
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from lerobot_dextac.features import FINGERS, marker_cloud_key, marker_valid_key
from lerobot_dextac.tactile.rerun_log import displacement_colors, log_fingertip  # noqa: F401 (re-exported)

TACTILE = "tactile"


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
            "lerobot-dextac-viz: the `rerun` viewer is not installed next to this Python (pip install rerun-sdk)"
        )
    return cli


def main(argv: list[str] | None = None) -> int:
    from lerobot.utils.utils import init_logging

    init_logging()
    p = argparse.ArgumentParser(prog="lerobot-dextac-viz", description=__doc__.split("\n\n")[0])
    p.add_argument("--root", required=True, help="dataset root")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--repo-id", default="local/dextac")
    p.add_argument("--save", default=None, help="write an .rrd file and exit (headless)")
    p.add_argument("--web", action="store_true", help="serve a web viewer for a browser on another machine")
    p.add_argument("--web-port", type=int, default=9090, help="port of the web viewer (--web)")
    p.add_argument("--grpc-port", type=int, default=9876, help="port the web viewer fetches the recording from (--web)")
    p.add_argument("--every", type=int, default=1, help="log the tactile entities of every n-th frame")
    args = p.parse_args(argv)
    from lerobot_dextac.extras import require

    require("rerun", "viz", "lerobot-dextac-viz")
    try:
        out = log_episode(args.root, args.episode, args.repo_id, save=args.save, every=args.every)
    except (ValueError, FileNotFoundError) as err:
        raise SystemExit(f"lerobot-dextac-viz: {err}") from None
    print(out, flush=True)
    if args.save:
        return 0
    cmd = [_rerun_cli(), out["rrd"]]
    if args.web:  # rerun's own web viewer serving the recording; Ctrl-C stops it
        cmd += ["--serve-web", "--web-viewer-port", str(args.web_port), "--port", str(args.grpc_port)]
        print(
            f"web viewer: open http://HOST:{args.web_port}/?url=rerun%2Bhttp%3A%2F%2FHOST%3A{args.grpc_port}%2Fproxy "
            f"with HOST this machine's name (ports {args.web_port} and {args.grpc_port}); Ctrl-C stops",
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
