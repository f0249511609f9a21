"""Integrity checks of a recorded DexTac dataset (loads it with ``LeRobotDataset``).

Checked: per-episode frame counts (metadata, rows, the demos' sidecar log, and the frames each video
file really holds for the episode: a streaming encoder that fell behind may have dropped some), frame
indices 0..n-1 and 30 Hz timestamps, force/CoP in ``observation.state`` against eqs. (1)-(4) on the
stored marker clouds (with the reference clouds, gain and threshold stored in ``meta/dextac_biotip.json``
when the dataset was written; within what the clouds' 10 um storage steps allow), and tactile images that
actually show something during contact (not blank, and different from the same finger's least-pressed
frame).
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

# Stored force/CoP must lie within what eqs. (2)-(4) can give on the stored clouds, whose coordinates are
# rounded to 10 um steps (datasets/schema.py): force_cop_errors bounds that rounding, and these tolerances
# cover what is left, the float32 storage of observation.state and of the reference cloud.
FORCE_TOL_N = 1e-3
COP_TOL_MM = 1e-2
FLOAT_SLACK_MM = 1e-5  # float32 rounding of a ~10 mm coordinate (1e-6 mm) and the 6-decimal reference cloud
# The rounding errors of the markers summed by eq. (3) are independent and uniform (the tracker's 0.01 mm
# noise dithers them): their sum stays within this many standard deviations.
ROUNDING_SUM_SIGMAS = 6.0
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
    max_force_dev_n: float = 0.0  # |stored - recomputed on the stored clouds|: what the 10 um steps changed
    max_cop_dev_mm: float = 0.0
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


def stored_clouds(columns: dict[str, np.ndarray], tactile: dict | None = None) -> dict[str, np.ndarray]:
    """{finger: (T, 415, 3) mm, NaN where lost} from a dataset's marker columns (``marker_cloud_key`` and
    ``marker_valid_key`` per finger) and its ``meta/dextac_biotip.json`` (None: today's reference dome)."""
    from lerobot_dextac.datasets.schema import decode_marker_cloud, reference_clouds

    refs = reference_clouds(tactile)
    return {f: decode_marker_cloud(columns[marker_cloud_key(f)], columns[marker_valid_key(f)], refs[f]) for f in FINGERS}


def _mean_bounds(base: np.ndarray, ambiguous: np.ndarray, fallback: float) -> tuple[float, float]:
    """Smallest and largest mean of ``base`` plus any subset of ``ambiguous`` (1-D), ``fallback`` being the
    value when the set is empty (eq. 4 then averages every valid marker). The extremes are means of base plus
    the k smallest (largest) ambiguous values, so checking every k is exact."""
    s, n = float(base.sum()), len(base)
    k = np.arange(len(ambiguous) + 1)

    def means(values):
        m = (s + np.concatenate([[0.0], np.cumsum(values)])) / np.maximum(n + k, 1)
        if n == 0:
            m[0] = fallback
        return m

    ascending = np.sort(ambiguous)
    return float(means(ascending).min()), float(means(ascending[::-1]).max())


def force_cop_errors(state: np.ndarray, names: list[str], clouds: dict[str, np.ndarray],
                     tactile: dict | None = None, position_error_mm: float | None = None) -> dict[str, np.ndarray]:
    """How far the stored force (N) and CoP (mm, worst of x/y) lie outside what eqs. (2)-(4) can give on
    the stored clouds (T, 415, 3), each coordinate known to ``position_error_mm`` (default: half the 10 um
    storage step, plus float32 slack). Zero when consistent; a cloud joined to the wrong frame, or a
    corrupted force, shows as a positive error. Bounds: a marker within that error of the press threshold
    may be pressed or not (both counted, exactly); the rounding errors of the pressed markers' z sum stay
    within ROUNDING_SUM_SIGMAS standard deviations. Also ``force_dev_n``/``cop_dev_mm``: |stored - eqs. (1)-(4)
    on the stored clouds| as they are, what the storage step actually changed. ``tactile``: the dataset's
    ``meta/dextac_biotip.json`` (reference clouds, gain, threshold); None = today's defaults (reference
    dome). Shapes (T, 3)."""
    from lerobot_dextac.datasets.schema import MARKER_STEP_MM, reference_clouds
    from lerobot_dextac.tactile import biotip

    e = MARKER_STEP_MM / 2 + FLOAT_SLACK_MM if position_error_mm is None else float(position_error_mm)
    e_norm = e * np.sqrt(3.0)
    sigma = e / np.sqrt(3.0)  # std of a uniform error of half-width e
    refs = reference_clouds(tactile)
    gain = (tactile or {}).get("force_gain_n_per_mm", biotip.FORCE_GAIN_N_PER_MM)
    thr = (tactile or {}).get("press_threshold_mm", biotip.PRESS_THRESHOLD_MM)
    idx = {n: i for i, n in enumerate(names)}
    t = len(state)
    out = {k: np.zeros((t, len(FINGERS))) for k in ("force_n", "cop_mm", "force_dev_n", "cop_dev_mm")}
    for j, f in enumerate(FINGERS):
        ref = refs[f]
        gain_f = gain.get(f, biotip.FORCE_GAIN_N_PER_MM) if isinstance(gain, dict) else gain
        for r in range(t):
            cloud = np.asarray(clouds[f][r], np.float64)
            stored_f = float(state[r, idx[f"{f}.force_n"]])
            stored_c = np.array([state[r, idx[f"{f}.cop_x_mm"]], state[r, idx[f"{f}.cop_y_mm"]]], np.float64)
            reading = biotip.read_markers(cloud, ref, threshold_mm=thr, force_gain_n_per_mm=gain_f)
            out["force_dev_n"][r, j] = abs(reading.force_n - stored_f)
            out["cop_dev_mm"][r, j] = float(np.max(np.abs(reading.cop_mm - stored_c)))
            valid = np.isfinite(cloud).all(axis=-1)
            norm = np.linalg.norm(np.nan_to_num(cloud - ref), axis=-1)
            sure = valid & (norm > thr + e_norm)
            maybe = valid & ~sure & (norm + e_norm > thr)
            press_z = -np.nan_to_num(cloud[:, 2] - ref[:, 2])  # eq. (3)'s -dP_z: > 0 under compression
            spread = ROUNDING_SUM_SIGMAS * sigma * np.sqrt(sure.sum())
            f_lo = press_z[sure].sum() - spread + np.minimum(0.0, press_z[maybe] - e).sum()
            f_hi = press_z[sure].sum() + spread + np.maximum(0.0, press_z[maybe] + e).sum()
            out["force_n"][r, j] = max(0.0, gain_f * f_lo - stored_f, stored_f - gain_f * f_hi)
            err_c = 0.0
            for axis in (0, 1):
                x = cloud[:, axis]
                lo, hi = _mean_bounds(x[sure], x[maybe], float(x[valid].mean()) if valid.any() else 0.0)
                err_c = max(err_c, lo - e - stored_c[axis], stored_c[axis] - hi - e)
            out["cop_mm"][r, j] = err_c
    return out


def video_frame_times_s(path: Path) -> np.ndarray:
    """Presentation times (s) of every frame stored in a video file, sorted (packets only: nothing decoded)."""
    import av

    with av.open(str(path)) as container:
        stream = container.streams.video[0]
        times = [float(p.pts * p.time_base) for p in container.demux(stream) if p.pts is not None]
    return np.sort(np.asarray(times))


def video_frames_in_episode(times_s: np.ndarray, from_s: float, to_s: float) -> int:
    """Frames of a file whose times fall in one episode's [from, to) segment (half a frame of slack)."""
    half = 0.5 / FPS
    return int(np.count_nonzero((times_s >= from_s - half) & (times_s < to_s - half)))


def check_dataset(root: str | Path, repo_id: str = "local/dextac", image_frames_per_episode: int = 3,
                  expected_frames: dict[int, int] | None = None) -> IntegrityReport:
    """Run every check; returns a report (``report.ok``, ``report.failures``)."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.schema import read_biotip_meta, read_episode_log

    root = Path(root)
    ds = LeRobotDataset(repo_id, root=root)
    rep = IntegrityReport(root=str(root), episodes=ds.meta.total_episodes, frames=ds.meta.total_frames)
    fail = rep.failures
    if ds.fps != FPS:
        fail.append(f"fps {ds.fps}, expected {FPS}")
    names = ds.meta.features["observation.state"]["names"]
    idx = {n: i for i, n in enumerate(names)}
    marker_keys = [k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))]
    has_markers = all(k in ds.meta.features for k in marker_keys)
    cols = ["episode_index", "frame_index", "timestamp", "observation.state"] + (marker_keys if has_markers else [])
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
    segments = {int(e["episode_index"]): e for e in ds.meta.episodes}  # one pass: each row formats ~200 stats
    ep_lengths = {ep: int(e["length"]) for ep, e in segments.items()}
    file_times: dict[Path, np.ndarray] = {}
    if len(ep_lengths) != rep.episodes:
        fail.append(f"{len(ep_lengths)} episode records but total_episodes={rep.episodes}")
    for ep, length in sorted(ep_lengths.items()):
        rows = np.flatnonzero(data["episode_index"] == ep)
        if len(rows) != length:
            fail.append(f"episode {ep}: {len(rows)} rows, metadata says {length}")
        if expected_frames is not None and expected_frames.get(ep, length) != length:
            fail.append(f"episode {ep}: {length} frames, the recording log says {expected_frames[ep]}")
        for key in ds.meta.video_keys:
            path = root / ds.meta.get_video_file_path(ep, key)
            if path not in file_times:
                file_times[path] = video_frame_times_s(path)
            seg = segments[ep]
            n = video_frames_in_episode(file_times[path], float(seg[f"videos/{key}/from_timestamp"]),
                                        float(seg[f"videos/{key}/to_timestamp"]))
            if n != length:
                fail.append(f"episode {ep}: {key} holds {n} video frames for its {length} frames (an encoder that "
                            "fell behind drops frames, and the later ones then show earlier moments)")
        fi = data["frame_index"][rows]
        if not np.array_equal(fi, np.arange(len(rows))):
            fail.append(f"episode {ep}: frame_index is not 0..{len(rows) - 1}")
        ts = data["timestamp"][rows]
        if not np.allclose(ts, np.arange(len(rows)) / FPS, atol=1e-4):
            fail.append(f"episode {ep}: timestamps are not frame_index/{FPS} s")
        if has_markers:
            clouds = stored_clouds({k: data[k][rows] for k in marker_keys}, tactile)
            errs = force_cop_errors(data["observation.state"][rows], names, clouds, tactile)
            rep.max_force_dev_n = max(rep.max_force_dev_n, float(errs["force_dev_n"].max(initial=0.0)))
            rep.max_cop_dev_mm = max(rep.max_cop_dev_mm, float(errs["cop_dev_mm"].max(initial=0.0)))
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
        if image_frames_per_episode <= 0:
            continue  # images not checked (a slice [-0:] would take every contact frame)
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
