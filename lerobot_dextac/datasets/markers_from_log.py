"""Add the robot's logged marker clouds to a dataset recorded with stock ``lerobot-record``.

Each episode of the dataset is a run of consecutive ``get_observation()`` calls of the robot, so it is a
run of consecutive rows in one of the robot's marker-log sessions (:mod:`lerobot_dextac.marker_log`)
whose float32 state equals the episode's ``observation.state`` row for row, exactly. Episodes are looked
up in recording order; rows from the reset phases (observed, not recorded) are skipped. An episode found
in no log is an error naming it: no dataset gets a partial set of clouds.

The columns are added with LeRobot's ``dataset_tools.add_features`` (into a new folder, then swapped in:
the original is kept until the new one loads), with LeRobot's own per-episode and aggregated stats, in
the layout ``lerobot-dextac-demos`` writes (``observation.tactile.<finger>_markers_disp_10um`` (415, 3) int16
displacements from the reference cloud, 0 for lost markers, ``..._markers_valid`` (415,) uint8, and the
per-finger CoP validity flags ``observation.tactile.cop_valid`` (3,) uint8 from the episode's forces).
"""

from __future__ import annotations

import logging
import shutil
from pathlib import Path

import numpy as np

from lerobot_dextac.datasets.schema import (
    BIOTIP_META,
    cop_valid_flags,
    encode_marker_cloud,
    marker_features,
    read_biotip_meta,
    write_biotip_meta,
)
from lerobot_dextac.features import COP_VALID_KEY, FINGERS, marker_cloud_key, marker_valid_key
from lerobot_dextac.marker_log import find_sessions, read_session
from lerobot_dextac.tactile.biotip import dome_markers

logger = logging.getLogger(__name__)


class MarkerLogError(RuntimeError):
    """The logs do not hold what the dataset needs; the dataset is left as it was."""


def _find_episode(state: np.ndarray, session_states: list, start: tuple[int, int]) -> tuple[int, int] | None:
    """(session, first row) of the first run of rows equal to ``state`` (T, 20) at or after ``start``."""
    for s in range(start[0], len(session_states)):
        rows = session_states[s]
        lo = start[1] if s == start[0] else 0
        for j in np.flatnonzero((rows[lo:] == state[0]).all(axis=1)) + lo:
            if j + len(state) <= len(rows) and np.array_equal(rows[j:j + len(state)], state):
                return s, int(j)
    return None


def add_markers_from_logs(root: str | Path, log_dirs, repo_id: str = "local/dextac") -> dict:
    """Add the three clouds (and their masks) to the dataset at ``root`` from the sessions under
    ``log_dirs``. Returns a report; a dataset that already has them is left alone."""
    from lerobot.datasets import LeRobotDataset
    from lerobot.datasets.compute_stats import aggregate_stats, compute_episode_stats
    from lerobot.datasets.dataset_tools import add_features

    root = Path(root)
    ds = LeRobotDataset(repo_id, root=root)
    keys = list(marker_features())
    if all(k in ds.meta.features for k in keys):
        return {"root": str(root), "added": False, "reason": "the dataset already holds the marker clouds"}
    sessions = [(p, *read_session(p)) for p in find_sessions(log_dirs)]  # (path, header, rows)
    sessions = [s for s in sessions if len(s[2])]
    if not sessions:
        raise MarkerLogError(f"no marker log under {[str(d) for d in log_dirs]}; the robot writes one per connection "
                             "(--robot.log_markers=true, folder --robot.marker_log_dir)")
    table = ds.hf_dataset.select_columns(["episode_index", "observation.state"]).with_format("numpy")
    ep_index = np.asarray(table["episode_index"])
    state = np.asarray(table["observation.state"], dtype=np.float32)
    n = len(ep_index)
    feats = marker_features()
    clouds = np.zeros((len(FINGERS), n, *feats[marker_cloud_key(FINGERS[0])]["shape"]), np.int16)
    valid = np.zeros((len(FINGERS), n, clouds.shape[2]), np.uint8)
    session_states = [rows["state"] for _, _, rows in sessions]
    at, used, tactile = (0, 0), [], None
    for ep in sorted(set(ep_index.tolist())):
        rows = np.flatnonzero(ep_index == ep)
        hit = _find_episode(state[rows], session_states, at)
        if hit is None:
            hit = _find_episode(state[rows], session_states, (0, 0))  # out of order (resumed)
        if hit is None:
            raise MarkerLogError(
                f"episode {ep} ({len(rows)} frames) is in none of the {len(sessions)} marker log(s) under "
                f"{[str(d) for d in log_dirs]}: recorded with --robot.log_markers=false, another "
                "--robot.marker_log_dir, "
                "or with a processor that changed observation.state; the dataset is unchanged"
            )
        s, j = hit
        path, header, log_rows = sessions[s]
        block = log_rows[j : j + len(rows)]
        refs = header.get("tactile", {}).get("reference_mm", {})
        if tactile is None and header.get("tactile"):
            tactile = header["tactile"]
        for i, f in enumerate(FINGERS):
            ref = np.asarray(refs[f], np.float32) if f in refs else dome_markers()  # lost markers are stored here
            clouds[i, rows], valid[i, rows] = encode_marker_cloud(block["markers_mm"][:, i], ref)
        used.append({"episode_index": int(ep), "log": path.name, "first_row": j, "frames": len(rows)})
        at = (s, j + len(rows))
    features = {}
    for i, f in enumerate(FINGERS):
        features[marker_cloud_key(f)] = (clouds[i], dict(feats[marker_cloud_key(f)]))
        features[marker_valid_key(f)] = (valid[i], dict(feats[marker_valid_key(f)]))
    names = ds.meta.features["observation.state"]["names"]
    features[COP_VALID_KEY] = (cop_valid_flags(state, names), dict(feats[COP_VALID_KEY]))
    work = root.with_name(root.name + ".adding-markers")
    old = root.with_name(root.name + ".before-markers")
    for p in (work, old):
        if p.exists():
            raise MarkerLogError(f"{p} exists (left by an interrupted run?): move it away first")
    add_features(ds, features, output_dir=work, repo_id=ds.repo_id)
    _copy_sidecars(root, work)
    if tactile and not (work / BIOTIP_META).is_file():
        write_biotip_meta(work, **tactile)
    _write_marker_stats(work, {k: v[0] for k, v in features.items()}, ep_index, compute_episode_stats, aggregate_stats)
    root.rename(old)
    try:
        check = LeRobotDataset(ds.repo_id, root=work)
        if check.meta.total_frames != n or not all(k in check.meta.features for k in keys):
            raise MarkerLogError(f"the rewritten dataset has {check.meta.total_frames} frames, expected {n}")
        work.rename(root)
    except BaseException:
        old.rename(root)  # the original back in place
        raise
    shutil.rmtree(old)
    return {"root": str(root), "added": True, "frames": n, "episodes": used}


def _copy_sidecars(src: Path, dst: Path) -> None:
    """Files LeRobot's copy does not know (our meta/dextac_* sidecars, anything else in meta/)."""
    for p in (src / "meta").iterdir():
        if p.is_file() and not (dst / "meta" / p.name).exists():
            shutil.copy2(p, dst / "meta" / p.name)


def _write_marker_stats(
    root: Path, values: dict[str, np.ndarray], ep_index: np.ndarray, compute_episode_stats, aggregate_stats
) -> None:
    """LeRobot's per-episode stats of the new columns in meta/episodes, and their aggregate in stats.json
    (``add_features`` copies the old stats only)."""
    import pandas as pd
    from lerobot.datasets.io_utils import load_stats, write_stats
    from lerobot.utils.utils import flatten_dict

    feats = marker_features()
    per_ep = {}
    for ep in sorted(set(ep_index.tolist())):
        rows = ep_index == ep
        per_ep[ep] = compute_episode_stats({k: v[rows] for k, v in values.items()}, {k: feats[k] for k in values})
    for path in sorted((root / "meta" / "episodes").glob("*/*.parquet")):
        df = pd.read_parquet(path)
        flat = [flatten_dict({"stats": per_ep[int(e)]}) for e in df["episode_index"]]
        for col in flat[0]:
            df[col] = [np.asarray(f[col]).tolist() for f in flat]
        df.to_parquet(path, index=False)
    stats = load_stats(root) or {}
    stats.update(aggregate_stats(list(per_ep.values())))
    write_stats(stats, root)


def marker_consistency(root: str | Path, repo_id: str = "local/dextac") -> dict:
    """Largest |stored - recomputed| force (N) and CoP (mm) over every frame, eqs. (3)-(4) recomputed on the
    stored clouds with the dataset's tactile parameters, beyond what the 10 um storage steps can explain
    (:func:`..integrity.force_cop_errors`): a cloud joined to the wrong frame shows here."""
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.integrity import COP_TOL_MM, FORCE_TOL_N, force_cop_errors, stored_clouds

    ds = LeRobotDataset(repo_id, root=root)
    cols = ["observation.state"] + [k for f in FINGERS for k in (marker_cloud_key(f), marker_valid_key(f))]
    table = ds.hf_dataset.select_columns(cols).with_format("numpy")
    tactile = read_biotip_meta(root)
    clouds = stored_clouds({k: np.asarray(table[k]) for k in cols[1:]}, tactile)
    errs = force_cop_errors(
        np.asarray(table["observation.state"]), ds.meta.features["observation.state"]["names"], clouds, tactile
    )
    ef, ec = float(errs["force_n"].max(initial=0.0)), float(errs["cop_mm"].max(initial=0.0))
    return {
        "max_force_err_n": ef,
        "max_cop_err_mm": ec,
        "ok": ef <= FORCE_TOL_N and ec <= COP_TOL_MM,
        "max_force_dev_n": float(errs["force_dev_n"].max(initial=0.0)),
        "max_cop_dev_mm": float(errs["cop_dev_mm"].max(initial=0.0)),
    }
