"""``lerobot-dextac-viz``: one episode of a DexTac dataset in rerun, with what lerobot-dataset-viz cannot
show: per fingertip the 3-D marker cloud coloured by displacement magnitude, the centre of pressure,
and the force over time, beside the fixed RGB and the six tactile images.

    lerobot-dextac-viz --root DIR --episode K               # opens the rerun viewer
    lerobot-dextac-viz --root DIR --episode K --save out.rrd  # headless: write a recording file

Entity layout: ``<finger>/markers`` (Points3D, mm, sensor frame), ``<finger>/cop`` (Points3D on the dome
apex plane), ``force/<finger>`` (Scalars, N), ``cop/<finger>/x|y`` (Scalars, mm), ``joints/<name>`` (rad),
``images/<camera>``. Timeline ``frame`` (frame_index) and ``time`` (s).
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from lerobot_dextac.features import CAMERAS, FINGERS, JOINT_KEYS, marker_cloud_key, marker_valid_key

DISP_FULL_SCALE_MM = 1.0  # displacement shown fully red


def displacement_colors(disp_mm: np.ndarray, full_scale_mm: float = DISP_FULL_SCALE_MM) -> np.ndarray:
    """(N,) displacement magnitudes (mm) -> (N, 3) uint8 colours, blue (0) to red (>= full scale);
    lost markers (NaN) grey."""
    s = np.clip(np.nan_to_num(disp_mm, nan=0.0) / full_scale_mm, 0.0, 1.0)
    rgb = np.stack([255 * s, 60 + 80 * (1 - np.abs(2 * s - 1)), 255 * (1 - s)], axis=1).astype(np.uint8)
    rgb[~np.isfinite(disp_mm)] = (128, 128, 128)
    return rgb


def _hwc(img) -> np.ndarray:
    a = img.numpy() if hasattr(img, "numpy") else np.asarray(img)
    if a.ndim == 3 and a.shape[0] in (1, 3):
        a = a.transpose(1, 2, 0)
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a * 255), 0, 255).astype(np.uint8)
    return a


def log_episode(root: str | Path, episode: int, repo_id: str = "local/dextac", save: str | None = None,
                spawn: bool = False, every: int = 1) -> dict:
    """Log one episode to rerun (to ``save`` if given). Returns counts of what was logged."""
    import rerun as rr
    import rerun.blueprint as rrb
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.tactile.biotip import DOME_RADIUS_MM, dome_markers

    ds = LeRobotDataset(repo_id, root=root, episodes=[episode])
    if ds.meta.total_episodes <= episode or episode < 0:
        raise ValueError(f"episode {episode} not in {root} (it has {ds.meta.total_episodes} episodes)")
    names = ds.meta.features["observation.state"]["names"]
    idx = {n: i for i, n in enumerate(names)}
    has_markers = all(marker_cloud_key(f) in ds.meta.features for f in FINGERS)
    cams = [c for c in CAMERAS if f"observation.images.{c}" in ds.meta.features]

    rr.init("lerobot_dextac_viz", spawn=spawn and save is None)
    if save:
        rr.save(save)
    views = [rrb.Spatial3DView(origin=f"{f}", name=f"{f} markers") for f in FINGERS] if has_markers else []
    views += [rrb.Spatial2DView(origin=f"images/{c}", name=c) for c in cams]
    views += [rrb.TimeSeriesView(origin="force", name="force (N)"), rrb.TimeSeriesView(origin="cop", name="CoP (mm)"),
              rrb.TimeSeriesView(origin="joints", name="joints (rad)")]
    rr.send_blueprint(rrb.Blueprint(rrb.Grid(*views)))

    ref = dome_markers()
    apex_z = DOME_RADIUS_MM
    n_logged = 0
    fps = ds.fps
    from tqdm import tqdm

    for i in tqdm(range(0, len(ds), max(1, every)), desc=f"episode {episode} to rerun", unit="frame"):
        item = ds[i]
        fi = int(item["frame_index"])
        rr.set_time("frame", sequence=fi)
        rr.set_time("time", duration=fi / fps)
        state = item["observation.state"].numpy()
        for f in FINGERS:
            force = float(state[idx[f"{f}.force_n"]])
            cop = np.array([state[idx[f"{f}.cop_x_mm"]], state[idx[f"{f}.cop_y_mm"]]])
            rr.log(f"force/{f}", rr.Scalars(force))
            rr.log(f"cop/{f}/x", rr.Scalars(float(cop[0])))
            rr.log(f"cop/{f}/y", rr.Scalars(float(cop[1])))
            if has_markers:
                cloud = item[marker_cloud_key(f)].numpy()
                valid_key = marker_valid_key(f)
                found = item[valid_key].numpy() > 0 if valid_key in item else np.ones(len(cloud), bool)
                cloud = cloud[found]  # lost markers are not drawn
                disp = np.linalg.norm(cloud - ref[found], axis=1)
                rr.log(f"{f}/markers", rr.Points3D(np.nan_to_num(cloud), colors=displacement_colors(disp), radii=0.12))
                rr.log(f"{f}/cop", rr.Points3D([[cop[0], cop[1], apex_z]], colors=[(255, 255, 0)],
                                               radii=0.2 + 0.1 * max(force, 0.0), labels=[f"{force:.2f} N"]))
        for k in JOINT_KEYS:
            rr.log(f"joints/{k.removesuffix('.pos')}", rr.Scalars(float(state[idx[k]])))
        for c in cams:
            rr.log(f"images/{c}", rr.Image(_hwc(item[f"observation.images.{c}"])))
        n_logged += 1
    if save:
        rr.disconnect()  # flush the file sink
    return {"frames_logged": n_logged, "markers": has_markers, "cameras": len(cams), "save": save}


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="lerobot-dextac-viz", description=__doc__.split("\n\n")[0])
    p.add_argument("--root", required=True, help="dataset root")
    p.add_argument("--episode", type=int, default=0)
    p.add_argument("--repo-id", default="local/dextac")
    p.add_argument("--save", default=None, help="write an .rrd file instead of opening the viewer (headless)")
    p.add_argument("--every", type=int, default=1, help="log every n-th frame")
    args = p.parse_args(argv)
    out = log_episode(args.root, args.episode, args.repo_id, save=args.save, spawn=args.save is None, every=args.every)
    print(out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
