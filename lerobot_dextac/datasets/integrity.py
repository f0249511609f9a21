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
    COP_VALID_KEY,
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
# Eq. (4)'s CoP is a mean of pressed markers, so it stays inside the gel's footprint (its outermost reference
# marker, 9.85 mm from the dome axis) up to how far the markers slide sideways. Estimate: under 1 mm; the
# largest tangential marker displacement in 10 demonstrations (30 mL, seeds 1000-1009) was 0.70 mm, on the
# thumb (docs/recording.md, "Integrity check").
GEL_EDGE_SLACK_MM = 1.0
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
    return {
        f: decode_marker_cloud(columns[marker_cloud_key(f)], columns[marker_valid_key(f)], refs[f]) for f in FINGERS
    }


def _mean_bounds(base: np.ndarray, ambiguous: np.ndarray, min_count: int) -> tuple[float, float]:
    """Smallest and largest mean of ``base`` plus any subset of ``ambiguous`` (1-D) that holds at least
    ``min_count`` values (the contact gate); (nan, nan) when no subset does. The extremes are means of base
    plus the k smallest (largest) ambiguous values, so checking every k is exact."""
    s, n = float(base.sum()), len(base)
    k = np.arange(len(ambiguous) + 1)
    allowed = n + k >= max(int(min_count), 1)
    if not allowed.any():
        return float("nan"), float("nan")

    def means(values):
        return ((s + np.concatenate([[0.0], np.cumsum(values)])) / np.maximum(n + k, 1))[allowed]

    ascending = np.sort(ambiguous)
    return float(means(ascending).min()), float(means(ascending[::-1]).max())


def gate_parameters(tactile: dict | None) -> tuple[int, float] | None:
    """(min_contact_markers, cop_min_force_n) a dataset's tactile sidecar recorded; None for a sidecar written
    before the contact gate existed (its CoP labels were never gated); today's defaults without a sidecar."""
    from lerobot_dextac.tactile import biotip

    if tactile is None:
        return biotip.MIN_CONTACT_MARKERS, biotip.COP_MIN_FORCE_N
    if "min_contact_markers" not in tactile or "cop_min_force_n" not in tactile:
        return None
    return int(tactile["min_contact_markers"]), float(tactile["cop_min_force_n"])


def gel_radius_mm(reference_mm: np.ndarray) -> float:
    """Radius (mm, sensor xy plane) of the gel's footprint: the outermost reference marker. Eq. (4)'s CoP, a
    mean of marker positions, cannot leave it by more than the markers' own displacement."""
    return float(np.nanmax(np.hypot(reference_mm[:, 0], reference_mm[:, 1])))


def force_cop_errors(
    state: np.ndarray,
    names: list[str],
    clouds: dict[str, np.ndarray],
    tactile: dict | None = None,
    position_error_mm: float | None = None,
) -> dict[str, np.ndarray]:
    """How far the stored force (N) and CoP (mm, worst of x/y) lie outside what the gated eqs. (2)-(4) can give
    on the stored clouds (T, 415, 3), each coordinate known to ``position_error_mm`` (default: half the 10 um
    storage step, plus float32 slack). Zero when consistent; a cloud joined to the wrong frame, a corrupted
    force, or a CoP stored without contact shows as a positive error. Bounds: a marker within that error of the
    press threshold may be pressed or not (both counted, exactly), so the contact gate may be passed or not;
    the rounding errors of the pressed markers' z sum stay within ROUNDING_SUM_SIGMAS standard deviations. A
    stored force below the CoP floor must come with the defined no-contact CoP. Also ``force_dev_n``/
    ``cop_dev_mm``: |stored - eqs. (1)-(4) on the stored clouds| as they are, what the storage step actually
    changed. ``tactile``: the dataset's ``meta/dextac_biotip.json`` (reference clouds, gain, threshold, gate);
    None = today's defaults (reference dome). Shapes (T, 3)."""
    from lerobot_dextac.datasets.schema import MARKER_STEP_MM, reference_clouds
    from lerobot_dextac.tactile import biotip

    e = MARKER_STEP_MM / 2 + FLOAT_SLACK_MM if position_error_mm is None else float(position_error_mm)
    e_norm = e * np.sqrt(3.0)
    sigma = e / np.sqrt(3.0)  # std of a uniform error of half-width e
    refs = reference_clouds(tactile)
    gain = (tactile or {}).get("force_gain_n_per_mm", biotip.FORCE_GAIN_N_PER_MM)
    thr = (tactile or {}).get("press_threshold_mm", biotip.PRESS_THRESHOLD_MM)
    min_markers, min_force = gate_parameters(tactile) or (biotip.MIN_CONTACT_MARKERS, biotip.COP_MIN_FORCE_N)
    no_contact = np.asarray(biotip.NO_CONTACT_COP_MM, np.float64)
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
            reading = biotip.read_markers(
                cloud,
                ref,
                threshold_mm=thr,
                force_gain_n_per_mm=gain_f,
                min_contact_markers=min_markers,
                cop_min_force_n=min_force,
            )
            out["force_dev_n"][r, j] = abs(reading.force_n - stored_f)
            out["cop_dev_mm"][r, j] = float(np.max(np.abs(reading.cop_mm - stored_c)))
            valid = np.isfinite(cloud).all(axis=-1)
            norm = np.linalg.norm(np.nan_to_num(cloud - ref), axis=-1)
            sure = valid & (norm > thr + e_norm)
            maybe = valid & ~sure & (norm + e_norm > thr)
            contact_possible = sure.sum() + maybe.sum() >= min_markers
            no_contact_possible = sure.sum() < min_markers
            press_z = -np.nan_to_num(cloud[:, 2] - ref[:, 2])  # eq. (3)'s -dP_z: > 0 under compression
            spread = ROUNDING_SUM_SIGMAS * sigma * np.sqrt(sure.sum())
            f_lo = gain_f * (press_z[sure].sum() - spread + np.minimum(0.0, press_z[maybe] - e).sum())
            f_hi = gain_f * (press_z[sure].sum() + spread + np.maximum(0.0, press_z[maybe] + e).sum())
            err_f = np.inf
            if contact_possible:
                err_f = max(0.0, f_lo - stored_f, stored_f - f_hi)
            if no_contact_possible:
                err_f = min(err_f, abs(stored_f))
            out["force_n"][r, j] = err_f
            if not biotip.cop_is_valid(stored_f, min_force):
                out["cop_mm"][r, j] = float(np.max(np.abs(stored_c - no_contact)))  # a CoP without contact
                continue
            err_c = float(np.max(np.abs(stored_c - no_contact))) if not contact_possible else 0.0
            for axis in (0, 1):
                if not contact_possible:
                    break
                x = cloud[:, axis]
                lo, hi = _mean_bounds(x[sure], x[maybe], min_markers)
                err_c = max(err_c, lo - e - stored_c[axis], stored_c[axis] - hi - e)
            out["cop_mm"][r, j] = err_c
    return out


def cop_label_problem(vectors: np.ndarray, names: list[str], tactile: dict | None = None) -> str | None:
    """What is wrong with the CoP labels of state or action rows (T, 20), or None: a CoP stored where the
    force says no contact (it must be the defined NO_CONTACT_COP_MM), or a CoP off the gel (farther from the
    dome axis than the gel's outermost reference marker plus GEL_EDGE_SLACK_MM)."""
    from lerobot_dextac.datasets.schema import reference_clouds
    from lerobot_dextac.tactile import biotip

    min_force = (gate_parameters(tactile) or (None, biotip.COP_MIN_FORCE_N))[1]
    idx = {n: i for i, n in enumerate(names)}
    refs = reference_clouds(tactile)
    for f in FINGERS:
        force = vectors[:, idx[f"{f}.force_n"]]
        cop = vectors[:, [idx[f"{f}.cop_x_mm"], idx[f"{f}.cop_y_mm"]]]
        invalid = ~biotip.cop_is_valid(force, min_force)
        stray = invalid & (np.abs(cop - np.asarray(biotip.NO_CONTACT_COP_MM)).max(axis=1) > COP_TOL_MM)
        if stray.any():
            r = int(np.flatnonzero(stray)[0])
            return (
                f"has {int(stray.sum())} {f} CoP values without contact (first: frame {r}, F = {force[r]:.4f} N, "
                f"CoP = {cop[r].round(2).tolist()} mm; below {min_force} N the CoP must be "
                f"{list(biotip.NO_CONTACT_COP_MM)})"
            )
        edge = gel_radius_mm(refs[f]) + GEL_EDGE_SLACK_MM
        off = np.hypot(cop[:, 0], cop[:, 1]) > edge
        if off.any():
            r = int(np.flatnonzero(off)[0])
            return (
                f"has {int(off.sum())} {f} CoP values off the gel (first: frame {r}, {np.hypot(*cop[r]):.2f} mm from "
                f"the dome axis; the gel ends within {edge:.1f} mm)"
            )
    return None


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


def check_dataset(
    root: str | Path,
    repo_id: str = "local/dextac",
    image_frames_per_episode: int = 3,
    expected_frames: dict[int, int] | None = None,
) -> IntegrityReport:
    """Run every check; returns a report (``report.ok``, ``report.failures``)."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.schema import BIOTIP_META, read_biotip_meta, read_episode_log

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
    has_flags = COP_VALID_KEY in ds.meta.features
    cols = (
        ["episode_index", "frame_index", "timestamp", "observation.state", "action"]
        + (marker_keys if has_markers else [])
        + ([COP_VALID_KEY] if has_flags else [])
    )
    table = ds.hf_dataset.select_columns(cols).with_format("numpy")
    data = {c: np.asarray(table[c]) for c in cols}
    if len(data["episode_index"]) != rep.frames:
        fail.append(f"{len(data['episode_index'])} rows but meta total_frames={rep.frames}")
    if expected_frames is None:
        log = read_episode_log(root)
        expected_frames = {e["episode_index"]: e["frames"] for e in log} if log else None
    tactile = read_biotip_meta(root)
    if tactile is not None and gate_parameters(tactile) is None:
        fail.append(
            f"{root / BIOTIP_META} has no contact gate (min_contact_markers, cop_min_force_n): recorded before "
            "CoP labels were gated, so frames without contact may carry a CoP; record it again"
        )
    if has_markers and tactile is None:
        logger.warning(
            "%s has no %s: recomputing force/CoP with today's reference dome and gain", root, "meta/dextac_biotip.json"
        )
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
        fail += _video_failures(ds, root, ep, length, segments[ep], file_times)
        fi = data["frame_index"][rows]
        if not np.array_equal(fi, np.arange(len(rows))):
            fail.append(f"episode {ep}: frame_index is not 0..{len(rows) - 1}")
        ts = data["timestamp"][rows]
        if not np.allclose(ts, np.arange(len(rows)) / FPS, atol=1e-4):
            fail.append(f"episode {ep}: timestamps are not frame_index/{FPS} s")
        episode = {c: data[c][rows] for c in cols}
        fail += [f"episode {ep}: {m}" for m in _label_failures(episode, names, tactile, has_flags)]
        if has_markers:
            fail += [f"episode {ep}: {m}" for m in _marker_failures(rep, episode, names, marker_keys, tactile)]
        fail += _image_failures(rep, ds, ep, episode["observation.state"], rows, idx, image_frames_per_episode)
    return rep


def _video_failures(ds, root: Path, ep: int, length: int, segment: dict, file_times: dict) -> list[str]:
    """Each video file must hold one frame per row of the episode (counted from its packets, nothing decoded)."""
    failures = []
    for key in ds.meta.video_keys:
        path = root / ds.meta.get_video_file_path(ep, key)
        if path not in file_times:
            file_times[path] = video_frame_times_s(path)
        n = video_frames_in_episode(file_times[path], float(segment[f"videos/{key}/from_timestamp"]),
                                    float(segment[f"videos/{key}/to_timestamp"]))
        if n != length:
            failures.append(f"episode {ep}: {key} holds {n} video frames for its {length} frames (an encoder that "
                            "fell behind drops frames, and the later ones then show earlier moments)")
    return failures


def _label_failures(episode: dict, names: list[str], tactile: dict | None, has_flags: bool) -> list[str]:
    """No CoP without contact or off the gel, in state and action; validity flags that agree with the forces."""
    from lerobot_dextac.datasets.schema import cop_valid_flags

    failures = []
    for column in ("observation.state", "action"):
        problem = cop_label_problem(np.asarray(episode[column], np.float64), names, tactile)
        if problem:
            failures.append(f"{column} {problem}")
    if has_flags and not np.array_equal(episode[COP_VALID_KEY], cop_valid_flags(episode["observation.state"], names)):
        failures.append(f"{COP_VALID_KEY} disagrees with the stored forces (tactile.biotip.cop_is_valid)")
    return failures


def _marker_failures(rep: IntegrityReport, episode: dict, names: list[str], marker_keys: list[str],
                     tactile: dict | None) -> list[str]:
    """Stored force/CoP against the gated eqs. (2)-(4) on the stored clouds; the report keeps the largest errors."""
    clouds = stored_clouds({k: episode[k] for k in marker_keys}, tactile)
    errs = force_cop_errors(episode["observation.state"], names, clouds, tactile)
    rep.max_force_dev_n = max(rep.max_force_dev_n, float(errs["force_dev_n"].max(initial=0.0)))
    rep.max_cop_dev_mm = max(rep.max_cop_dev_mm, float(errs["cop_dev_mm"].max(initial=0.0)))
    rep.max_force_err_n = max(rep.max_force_err_n, float(errs["force_n"].max(initial=0.0)))
    rep.max_cop_err_mm = max(rep.max_cop_err_mm, float(errs["cop_mm"].max(initial=0.0)))
    bad = np.flatnonzero((errs["force_n"] > FORCE_TOL_N).any(1) | (errs["cop_mm"] > COP_TOL_MM).any(1))
    if not len(bad):
        return []
    r = int(bad[0])
    return [f"{len(bad)} frames (first: {r}) whose stored force/CoP differ from eqs. (3)-(4) on the stored markers "
            f"by up to {errs['force_n'][r].max():.4f} N / {errs['cop_mm'][r].max():.4f} mm"]


def _image_failures(rep: IntegrityReport, ds, ep: int, state: np.ndarray, rows: np.ndarray, idx: dict,
                    frames: int) -> list[str]:
    """Tactile images during contact (the ``frames`` frames of largest total force): not blank, and unlike the
    pressing finger's least-pressed frame."""
    total = sum(state[:, idx[f"{f}.force_n"]] for f in FINGERS)
    contact = np.flatnonzero(total > CONTACT_FORCE_N)
    if len(contact) == 0:
        return [f"episode {ep}: no frame with contact force > {CONTACT_FORCE_N} N"]
    if frames <= 0:
        return []  # images not checked (a slice [-0:] would take every contact frame)
    failures, items = [], {}
    for r in contact[np.argsort(total[contact])[-frames:]]:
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
                changed = int((np.abs(img - img0) > IMAGE_CHANGE_LEVELS).sum())
                if img.std() < IMAGE_MIN_STD:
                    failures.append(f"episode {ep} frame {r}: {key} is blank during contact (std {img.std():.2f})")
                elif changed < max(4, IMAGE_MIN_CHANGED_FRACTION * img.size):
                    failures.append(f"episode {ep} frame {r}: {key} looks the same at {force[r]:.2f} N as at "
                                    f"{force[r0]:.2f} N (frame {r0})")
    return failures


PROG = "python -m lerobot_dextac.datasets.integrity"


@dataclass
class IntegrityConfig:
    """Integrity checks of a DexTac dataset: frame counts, timestamps, videos, force/CoP against the clouds."""

    # Root of the dataset to check (the folder holding meta/ and data/).
    root: str
    # Repo id to open the dataset with (LeRobot's --repo_id; a local dataset needs no real one).
    repo_id: str = "local/dextac"

    def __post_init__(self) -> None:
        if not self.root:
            raise ValueError(f"--root must name the dataset folder, got {self.root!r}")
        if not self.repo_id:
            raise ValueError(f"--repo_id must not be empty, got {self.repo_id!r}")


def main(argv: list[str] | None = None) -> int:
    import json

    from lerobot_dextac.cli_args import parse_cli

    cfg = parse_cli(IntegrityConfig, argv, PROG)
    rep = check_dataset(cfg.root, cfg.repo_id)
    print(json.dumps({k: v for k, v in rep.__dict__.items()}, indent=1))
    return 0 if rep.ok else 1


if __name__ == "__main__":
    raise SystemExit(main())
