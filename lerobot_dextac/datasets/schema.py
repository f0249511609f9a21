"""Dataset features of DexTac recordings, built with LeRobot's own ``hw_to_dataset_features`` from the
robot's observation/action features, so ``lerobot-record`` and ``lerobot-dextac-demos`` write the same
columns. The demos writer adds the three (415, 3) marker clouds, which lerobot-record cannot store.
"""

from __future__ import annotations

import json
from pathlib import Path

from lerobot.utils.constants import ACTION, OBS_STR
from lerobot.utils.feature_utils import hw_to_dataset_features

from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    COP_VALID_KEY,
    DEFAULT_IMAGE_HW,
    FINGERS,
    FIXED_CAMERA,
    STATE_KEYS,
    marker_cloud_key,
    marker_valid_key,
)
from lerobot_dextac.tactile.biotip import N_MARKERS

EPISODES_META = "meta/dextac_episodes.jsonl"  # our sidecar: per-episode seed, syringe, outcome, frames
# Our sidecar: what eqs. (1)-(4) used when the dataset was written (reference clouds P_i(0) per finger, force
# gain, press threshold), so force/CoP can be recomputed from the stored clouds whatever the code says later.
BIOTIP_META = "meta/dextac_biotip.json"

# Stored marker clouds are displacements from P_i(0) in int16 steps of 10 um: a tenth of the float32 bytes in
# LeRobot's dictionary-encoded parquet, and well under the tracker's own noise (0.01 mm std per axis,
# sim/marker_tracking.py): the rounding adds a uniform error of 0.0029 mm std. The step is part of the key's
# unit ("dxyz_10um"), so a reader needs nothing else.
MARKER_STEP_MM = 0.01

# LeRobot adds these to every dataset; they are not part of what we compare between schemas.
DEFAULT_KEYS = ("timestamp", "frame_index", "episode_index", "index", "task_index")


def hardware_features(fixed_camera_hw=DEFAULT_IMAGE_HW, tactile_hw=DEFAULT_IMAGE_HW) -> tuple[dict, dict]:
    """(observation_features, action_features) of the ``gex_dextac`` robot, without building it."""
    obs: dict = {k: float for k in STATE_KEYS}
    for cam in CAMERAS:
        hw = fixed_camera_hw if cam == FIXED_CAMERA else tactile_hw
        obs[cam] = (int(hw[0]), int(hw[1]), 3)
    return obs, {k: float for k in ACTION_KEYS}


def marker_features() -> dict:
    """The tactile features that LeRobot's ``hw_to_dataset_features`` cannot carry (it knows scalars and
    images): the three marker clouds with their masks, and the per-finger CoP validity flags."""
    feats = {}
    for f in FINGERS:
        feats[marker_cloud_key(f)] = {"dtype": "int16", "shape": (N_MARKERS, 3), "names": ["marker", "dxyz_10um"]}
        feats[marker_valid_key(f)] = {"dtype": "uint8", "shape": (N_MARKERS,), "names": None}
    feats[COP_VALID_KEY] = {"dtype": "uint8", "shape": (len(FINGERS),), "names": list(FINGERS)}
    return feats


def cop_valid_flags(state, names=STATE_KEYS):
    """(..., 3) uint8 CoP validity flags (:data:`COP_VALID_KEY`) of state rows (..., len(names)): the rule of
    ``tactile.biotip.cop_is_valid`` on each finger's stored force."""
    import numpy as np

    from lerobot_dextac.tactile.biotip import cop_is_valid

    idx = [list(names).index(f"{f}.force_n") for f in FINGERS]
    return cop_is_valid(np.asarray(state, np.float64)[..., idx]).astype(np.uint8)


def encode_marker_cloud(cloud_mm, reference_mm):
    """(displacement, validity mask) for a dataset frame: eq. (1)'s dP_i = P_i - P_i(0) in int16 steps of
    :data:`MARKER_STEP_MM`; a lost marker (NaN) is stored as 0 with mask 0, so stored values stay finite.
    Works on (..., N, 3)."""
    import numpy as np

    cloud = np.asarray(cloud_mm, dtype=np.float64)
    valid = np.isfinite(cloud).all(axis=-1)
    ref = np.asarray(reference_mm, np.float64)
    steps = np.rint((np.where(valid[..., None], cloud, ref) - ref) / MARKER_STEP_MM)  # lost: exactly 0
    if steps.size and np.abs(steps).max() > np.iinfo(np.int16).max:
        worst = float(np.abs(steps).max() * MARKER_STEP_MM)
        raise ValueError(f"a marker moved {worst:.1f} mm from its reference position; stored clouds allow up to "
                         f"{np.iinfo(np.int16).max * MARKER_STEP_MM:.0f} mm (is the reference cloud the sensor's own?)")
    return steps.astype(np.int16), valid.astype(np.uint8)


def decode_marker_cloud(stored_steps, valid, reference_mm):
    """The inverse of :func:`encode_marker_cloud`: marker positions in mm, sensor frame, NaN where the mask
    says lost; each coordinate within MARKER_STEP_MM / 2 of the tracked one. Works on (..., N, 3)."""
    import numpy as np

    cloud = np.asarray(reference_mm, np.float64) + np.asarray(stored_steps, np.float64) * MARKER_STEP_MM
    return np.where(np.asarray(valid)[..., None] > 0.5, cloud, np.nan)


def dataset_features(fixed_camera_hw=DEFAULT_IMAGE_HW, tactile_hw=DEFAULT_IMAGE_HW, use_videos: bool = True,
                     markers: bool = True) -> dict:
    """Features dict for ``LeRobotDataset.create``: ``observation.state`` (20), ``action`` (20), seven
    ``observation.images.*`` and, with ``markers``, ``observation.tactile.<finger>_markers_disp_10um`` (415, 3)
    with its validity mask ``observation.tactile.<finger>_markers_valid`` (415,)."""
    obs, act = hardware_features(fixed_camera_hw, tactile_hw)
    feats = {**hw_to_dataset_features(act, ACTION, use_videos), **hw_to_dataset_features(obs, OBS_STR, use_videos)}
    if markers:
        feats.update(marker_features())
    return feats


def _normalise(feats: dict) -> dict:
    """Comparable form: dtype, shape and names of every user feature (JSON round trip turns tuples into lists)."""
    out = {}
    for k, v in feats.items():
        if k in DEFAULT_KEYS:
            continue
        out[k] = {"dtype": v["dtype"], "shape": list(v["shape"]), "names": v.get("names")}
    return json.loads(json.dumps(out))


def schema_differences(existing: dict, wanted: dict) -> list[str]:
    """Human-readable differences between two feature dicts (empty when compatible)."""
    a, b = _normalise(existing), _normalise(wanted)
    diffs = [f"missing feature {k!r}" for k in b if k not in a]
    diffs += [f"unexpected feature {k!r}" for k in a if k not in b]
    for k in a.keys() & b.keys():
        for field in ("dtype", "shape", "names"):
            if a[k][field] != b[k][field]:
                diffs.append(f"{k}: {field} {a[k][field]!r} in the dataset, {b[k][field]!r} wanted")
    return sorted(diffs)


class SchemaMismatch(ValueError):
    pass


def check_root(root: str | Path, features: dict) -> bool:
    """Decide what may happen at ``root`` before anything is written.

    Returns False when the root does not exist (create it), True when it holds a LeRobot dataset with
    exactly these features (it may be resumed). Raises :class:`SchemaMismatch` when it holds a dataset of
    another schema and ``FileExistsError`` when it is a non-empty folder without a dataset; in both cases
    nothing there is touched.
    """
    root = Path(root)
    if not root.exists() or (root.is_dir() and not any(root.iterdir())):
        return False
    info = root / "meta" / "info.json"
    if not info.is_file():
        raise FileExistsError(f"dataset root {str(root)!r} exists and is not a LeRobot dataset (no meta/info.json); "
                              "choose an empty or new --root")
    existing = json.loads(info.read_text())["features"]
    diffs = schema_differences(existing, features)
    if diffs:
        raise SchemaMismatch(
            f"dataset root {str(root)!r} already holds a dataset with a different schema; left untouched. "
            f"Differences: {'; '.join(diffs[:8])}{' …' if len(diffs) > 8 else ''}. Use a new --root."
        )
    return True


def read_episode_log(root: str | Path) -> list[dict]:
    """The per-episode log the demos writer keeps next to LeRobot's metadata (empty if absent)."""
    path = Path(root) / EPISODES_META
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def write_biotip_meta(root: str | Path, reference_mm: dict, force_gain_n_per_mm: float | dict[str, float],
                      press_threshold_mm: float, min_contact_markers: int | None = None,
                      cop_min_force_n: float | None = None) -> None:
    """``force_gain_n_per_mm``: one gain, or one per finger (real sensors calibrated apart). The contact gate
    (``min_contact_markers``, ``cop_min_force_n``; None: biotip's defaults) is recorded beside them."""
    from lerobot_dextac.tactile import biotip

    path = Path(root) / BIOTIP_META
    gain = ({f: float(g) for f, g in force_gain_n_per_mm.items()} if isinstance(force_gain_n_per_mm, dict)
            else float(force_gain_n_per_mm))
    path.write_text(json.dumps({
        "force_gain_n_per_mm": gain, "press_threshold_mm": float(press_threshold_mm),
        "min_contact_markers": int(biotip.MIN_CONTACT_MARKERS if min_contact_markers is None else min_contact_markers),
        "cop_min_force_n": float(biotip.COP_MIN_FORCE_N if cop_min_force_n is None else cop_min_force_n),
        "reference_markers_mm": {f: [[round(float(v), 6) for v in p] for p in ref] for f, ref in reference_mm.items()},
    }))


def reference_clouds(tactile: dict | None) -> dict:
    """{finger: (415, 3) P_i(0), mm} from a dataset's ``meta/dextac_biotip.json`` (:func:`read_biotip_meta`);
    a finger it lacks, or no sidecar (None), gets today's reference dome."""
    import numpy as np

    from lerobot_dextac.tactile.biotip import dome_markers

    refs = (tactile or {}).get("reference_markers_mm") or {}
    return {f: np.asarray(refs[f], np.float64) if f in refs else dome_markers() for f in FINGERS}


def read_biotip_meta(root: str | Path) -> dict | None:
    """The sidecar as {force_gain_n_per_mm, press_threshold_mm, min_contact_markers, cop_min_force_n,
    reference_markers_mm: {finger: (415, 3)}}. A sidecar written before the contact gate lacks its two keys:
    its CoP labels were never gated, and the integrity check says so."""
    path = Path(root) / BIOTIP_META
    if not path.is_file():
        return None
    meta = json.loads(path.read_text())
    import numpy as np

    meta["reference_markers_mm"] = {f: np.asarray(v, dtype=np.float64) for f, v in meta["reference_markers_mm"].items()}
    return meta
