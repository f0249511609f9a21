"""Integrity checks of a recorded DexTac dataset (loads it with ``LeRobotDataset``).

Checked: per-episode frame counts (metadata, rows, the demos' sidecar log), frame indices 0..n-1 and
30 Hz timestamps, force/CoP in ``observation.state`` recomputed from the stored marker clouds with
eqs. (1)-(4) (``biotip.read_markers`` with the reference clouds, gain and threshold stored in
``meta/dextac_biotip.json`` when the dataset was written), and tactile images that actually show
something during contact (not blank, and different from the same finger's least-pressed frame).
"""

from __future__ import annotations

import logging
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from lerobot_dextac.features import (
    FINGERS,
    FPS,
    marker_cloud_key,
    marker_valid_key,
    tactile_camera,
)

logger = logging.getLogger(__name__)

# float32 storage of markers (about 1e-6 mm at 10 mm) and of force/CoP: what survives is rounding,
# plus a marker sitting on the 0.05 mm press threshold flipping in or out of the pressed set (seen once in
# 3836 frames: 0.0017 N / 0.067 mm), which the slack on the threshold below absorbs.
FORCE_TOL_N = 1e-3
COP_TOL_MM = 1e-2
THRESHOLD_SLACK_MM = 1e-4  # float32 rounding of a ~10 mm coordinate is about 1e-6 mm
CONTACT_FORCE_N = 0.3  # frames above this count as "in contact" for the image check
IMAGE_MIN_STD = 3.0  # grey levels: a blank or constant image fails
# Contact moves only the dots under the contact: at least this fraction of the pixels (and 4) must differ
# by more than IMAGE_CHANGE_LEVELS grey levels from the finger's least-pressed frame of the episode.
# Measured at about 1.1 N: 0.5% of the pixels at 48x64, 1.9% at 96x128 on the least-changed side camera.
IMAGE_CHANGE_LEVELS = 5.0
IMAGE_MIN_CHANGED_FRACTION = 0.002


@dataclass
class IntegrityReport:
    root: str
    episodes: int = 0
    frames: int = 0
    max_force_err_n: float = 0.0
    max_cop_err_mm: float = 0.0
    contact_frames_checked: int = 0
    failures: list[str] = field(default_factory=list)

    @property
    def ok(self) -> bool:
        return not self.failures

    def raise_if_failed(self) -> None:
        if self.failures:
            raise AssertionError(f"dataset {self.root} failed integrity checks:\n- " + "\n- ".join(self.failures[:20]))


def _gray(img) -> np.ndarray:
    a = np.asarray(img, dtype=np.float32)
    if a.ndim == 3 and a.shape[0] in (1, 3):  # LeRobot returns CHW float in [0, 1]
        a = a.transpose(1, 2, 0) * 255.0
    return a.mean(axis=-1)


def force_cop_errors(state: np.ndarray, names: list[str], clouds: dict[str, np.ndarray],
                     tactile: dict | None = None) -> dict[str, np.ndarray]:
    """|stored - recomputed| force (N) and CoP (mm, max of x/y) per frame and finger, recomputing with
    ``biotip.read_markers`` on the stored clouds (T, 415, 3). ``tactile``: the dataset's
    ``meta/dextac_biotip.json`` (reference clouds, gain, threshold); None = today's defaults (reference
    dome). Shapes (T, 3)."""
    from lerobot_dextac.tactile import biotip

    refs = (tactile or {}).get("reference_markers_mm") or {}
    gain = (tactile or {}).get("force_gain_n_per_mm", biotip.FORCE_GAIN_N_PER_MM)
    thr = (tactile or {}).get("press_threshold_mm", biotip.PRESS_THRESHOLD_MM)
    idx = {n: i for i, n in enumerate(names)}
    t = len(state)
    ef, ec = np.zeros((t, len(FINGERS))), np.zeros((t, len(FINGERS)))
    for j, f in enumerate(FINGERS):
        ref = refs.get(f)
        ref = biotip.dome_markers() if ref is None else ref
        gain_f = gain.get(f, biotip.FORCE_GAIN_N_PER_MM) if isinstance(gain, dict) else gain
        for r in range(t):
            stored_f = state[r, idx[f"{f}.force_n"]]
            stored_c = state[r, [idx[f"{f}.cop_x_mm"], idx[f"{f}.cop_y_mm"]]]
            best = None
            # A marker displaced by the press threshold to within float32 rounding can fall on either side
            # of eq. (2) once stored: accept the reading with the threshold nudged by THRESHOLD_SLACK_MM.
            for th in (thr, thr - THRESHOLD_SLACK_MM, thr + THRESHOLD_SLACK_MM):
                reading = biotip.read_markers(clouds[f][r], ref, threshold_mm=th, force_gain_n_per_mm=gain_f)
                err = (abs(reading.force_n - stored_f), float(np.max(np.abs(reading.cop_mm - stored_c))))
                if best is None or max(err[0] / FORCE_TOL_N, err[1] / COP_TOL_MM) < max(best[0] / FORCE_TOL_N, best[1] / COP_TOL_MM):
                    best = err
                if err[0] <= FORCE_TOL_N and err[1] <= COP_TOL_MM:
                    break
            ef[r, j], ec[r, j] = best
    return {"force_n": ef, "cop_mm": ec}


def check_dataset(root: str | Path, repo_id: str = "local/dextac", image_frames_per_episode: int = 3,
                  expected_frames: dict[int, int] | None = None) -> IntegrityReport:
    """Run every check; returns a report (``report.ok``, ``report.failures``)."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.schema import (
        decode_marker_cloud,
        read_biotip_meta,
        read_episode_log,
    )
    root = Path(root)
    ds = LeRobotDataset(repo_id, root=root)
    rep = IntegrityReport(root=str(root), episodes=ds.meta.total_episodes, frames=ds.meta.total_frames)
    fail = rep.failures
    if ds.fps != FPS:
        fail.append(f"fps {ds.fps}, expected {FPS}")
    names = ds.meta.features["observation.state"]["names"]
    idx = {n: i for i, n in enumerate(names)}
    marker_keys = [marker_cloud_key(f) for f in FINGERS]
    has_markers = all(k in ds.meta.features for k in marker_keys)
    valid_keys = [marker_valid_key(f) for f in FINGERS]
    has_masks = has_markers and all(k in ds.meta.features for k in valid_keys)
    cols = ["episode_index", "frame_index", "timestamp", "observation.state"] + (marker_keys if has_markers else [])
    cols += valid_keys if has_masks else []
    table = ds.hf_dataset.select_columns(cols).with_format("numpy")
    data = {c: np.asarray(table[c]) for c in cols}
    if len(data["episode_index"]) != rep.frames:
        fail.append(f"{len(data['episode_index'])} rows but meta total_frames={rep.frames}")
    if expected_frames is None:
        log = read_episode_log(root)
        expected_frames = {e["episode_index"]: e["frames"] for e in log} if log else None
    tactile = read_biotip_meta(root)
    if has_markers and tactile is None:
        logger.warning("%s has no %s: recomputing force/CoP with today's reference dome and gain", root, "meta/dextac_biotip.json")
    ep_lengths = {int(e["episode_index"]): int(e["length"]) for e in ds.meta.episodes}
    if len(ep_lengths) != rep.episodes:
        fail.append(f"{len(ep_lengths)} episode records but total_episodes={rep.episodes}")
    for ep, length in sorted(ep_lengths.items()):
        rows = np.flatnonzero(data["episode_index"] == ep)
        if len(rows) != length:
            fail.append(f"episode {ep}: {len(rows)} rows, metadata says {length}")
        if expected_frames is not None and expected_frames.get(ep, length) != length:
            fail.append(f"episode {ep}: {length} frames, the recording log says {expected_frames[ep]}")
        fi = data["frame_index"][rows]
        if not np.array_equal(fi, np.arange(len(rows))):
            fail.append(f"episode {ep}: frame_index is not 0..{len(rows) - 1}")
        ts = data["timestamp"][rows]
        if not np.allclose(ts, np.arange(len(rows)) / FPS, atol=1e-4):
            fail.append(f"episode {ep}: timestamps are not frame_index/{FPS} s")
        if has_markers:
            clouds = {f: data[marker_cloud_key(f)][rows] for f in FINGERS}
            if has_masks:  # lost markers back to NaN, as the readout saw them
                clouds = {f: decode_marker_cloud(c, data[marker_valid_key(f)][rows]) for f, c in clouds.items()}
            errs = force_cop_errors(data["observation.state"][rows], names, clouds, tactile)
            rep.max_force_err_n = max(rep.max_force_err_n, float(errs["force_n"].max(initial=0.0)))
            rep.max_cop_err_mm = max(rep.max_cop_err_mm, float(errs["cop_mm"].max(initial=0.0)))
            bad = np.flatnonzero((errs["force_n"] > FORCE_TOL_N).any(1) | (errs["cop_mm"] > COP_TOL_MM).any(1))
            if len(bad):
                r = int(bad[0])
                fail.append(f"episode {ep}: {len(bad)} frames (first: {r}) whose stored force/CoP differ from eqs. "
                            f"(3)-(4) on the stored markers by up to {errs['force_n'][r].max():.4f} N / "
                            f"{errs['cop_mm'][r].max():.4f} mm")
        # Tactile images during contact: a few frames with the largest total force.
        state = data["observation.state"][rows]
        total = sum(state[:, idx[f"{f}.force_n"]] for f in FINGERS)
        contact = np.flatnonzero(total > CONTACT_FORCE_N)
        if len(contact) == 0:
            fail.append(f"episode {ep}: no frame with contact force > {CONTACT_FORCE_N} N")
            continue
        picks = contact[np.argsort(total[contact])[-image_frames_per_episode:]]
        items = {}
        for r in picks:
            item = ds[int(rows[r])]
            rep.contact_frames_checked += 1
            for f in FINGERS:
                force = state[:, idx[f"{f}.force_n"]]
                r0 = int(np.argmin(force))  # this finger's least-pressed frame is the reference image
                if force[r] - force[r0] <= CONTACT_FORCE_N:
                    continue  # this finger is not the one pressing harder here
                if r0 not in items:
                    items[r0] = ds[int(rows[r0])]
                for side in ("left", "right"):
                    key = f"observation.images.{tactile_camera(f, side)}"
                    img, img0 = _gray(item[key]), _gray(items[r0][key])
                    if img.std() < IMAGE_MIN_STD:
                        fail.append(f"episode {ep} frame {r}: {key} is blank during contact (std {img.std():.2f})")
                    elif int((np.abs(img - img0) > IMAGE_CHANGE_LEVELS).sum()) < max(4, IMAGE_MIN_CHANGED_FRACTION * img.size):
                        fail.append(f"episode {ep} frame {r}: {key} looks the same at {force[r]:.2f} N as at "
                                    f"{force[r0]:.2f} N (frame {r0})")
    return rep


def main(argv: list[str] | None = None) -> int:
    import argparse
    import json

    p = argparse.ArgumentParser(description="Integrity checks of a DexTac dataset")
    p.add_argument("--root", required=True)
    p.add_argument("--repo-id", default="local/dextac")
    args = p.parse_args(argv)
    rep = check_dataset(args.root, args.repo_id)
    print(json.dumps({k: v for k, v in rep.__dict__.items()}, indent=1))
    return 0 if rep.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
