"""The DexTac sample filter: drop samples in which the hand barely moves.

A sample (frame) t is kept when its largest joint change is at least ``threshold_deg`` (paper: 0.5°):
max_j |action.joint_j(t) - observation.state.joint_j(t)| >= threshold. In a taught dataset the action's
joint part is the joint position after the frame, so this is the joint motion the frame teaches.

Two ways to use it:
- training time: ``kept_indices(dataset)`` -> global frame indices for ``torch.utils.data.Subset``;
- offline: ``filter_dataset(src_root, dst_root)`` (CLI ``lerobot-dextac-filter``) writes a new
  LeRobotDataset with the kept frames of every episode (re-indexed, 30 Hz timestamps), same features.
"""

from __future__ import annotations

import json
import logging
from pathlib import Path

import numpy as np

from lerobot_dextac.features import JOINT_KEYS

logger = logging.getLogger(__name__)
PAPER_THRESHOLD_DEG = 0.5


def joint_change_deg(
    state: np.ndarray, action: np.ndarray, state_names: list[str], action_names: list[str]
) -> np.ndarray:
    """Largest |action joint - state joint| per frame, degrees. state/action: (T, D)."""
    si = [state_names.index(k) for k in JOINT_KEYS]
    ai = [action_names.index(k) for k in JOINT_KEYS]
    return np.degrees(np.abs(np.asarray(action)[:, ai] - np.asarray(state)[:, si]).max(axis=1))


def keep_mask(dataset, threshold_deg: float = PAPER_THRESHOLD_DEG) -> np.ndarray:
    """Boolean mask over all frames of a LeRobotDataset (in its row order)."""
    if not threshold_deg >= 0:
        raise ValueError(f"threshold_deg must be >= 0, got {threshold_deg!r}")
    feats = dataset.meta.features
    for key in ("observation.state", "action"):
        missing = [k for k in JOINT_KEYS if k not in (feats.get(key, {}).get("names") or [])]
        if missing:
            raise ValueError(f"dataset has no joint names {missing[:3]}… in {key!r}: not a DexTac dataset")
    table = dataset.hf_dataset.select_columns(["observation.state", "action"]).with_format("numpy")
    change = joint_change_deg(
        np.asarray(table["observation.state"]),
        np.asarray(table["action"]),
        feats["observation.state"]["names"],
        feats["action"]["names"],
    )
    return change >= threshold_deg


def kept_indices(dataset, threshold_deg: float = PAPER_THRESHOLD_DEG) -> np.ndarray:
    """Indices (into ``dataset``) of the frames the filter keeps: ``Subset(dataset, kept_indices(dataset))``."""
    return np.flatnonzero(keep_mask(dataset, threshold_deg))


def _to_hwc_uint8(x) -> np.ndarray:
    a = x.numpy() if hasattr(x, "numpy") else np.asarray(x)  # PIL images -> HWC uint8
    if a.dtype != np.uint8:
        a = np.clip(np.rint(a * 255.0), 0, 255).astype(np.uint8)
    if a.ndim == 3 and a.shape[0] in (1, 3):
        a = a.transpose(1, 2, 0)  # LeRobot returns CHW; add_frame wants HWC
    return np.ascontiguousarray(a)


def filter_dataset(
    src_root: str | Path,
    dst_root: str | Path,
    threshold_deg: float = PAPER_THRESHOLD_DEG,
    src_repo_id: str = "local/dextac",
    dst_repo_id: str | None = None,
    min_frames: int = 1,
    use_videos: bool | None = None,
    episodes: list[int] | None = None,
) -> dict:
    """Write the kept frames of ``src_root`` into a new dataset at ``dst_root`` (must not exist).

    Episodes left with fewer than ``min_frames`` frames are dropped. ``use_videos``: store the images as
    video (True) or PNG (False); None keeps the source's storage. ``episodes``: the source episodes to
    take (None: all); the others are left out whole. Returns a summary with the kept fraction per
    episode. The source is only read.
    """
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.datasets.schema import DEFAULT_KEYS, read_episode_log

    src_root, dst_root = Path(src_root), Path(dst_root)
    if dst_root.exists() and any(dst_root.iterdir()):
        raise FileExistsError(f"filter output {str(dst_root)!r} exists and is not empty; choose a new folder")
    if dst_root.resolve() == src_root.resolve():
        raise ValueError("filter output must differ from the source dataset")
    src = LeRobotDataset(src_repo_id, root=src_root)
    mask = keep_mask(src, threshold_deg)
    ep_col = np.asarray(src.hf_dataset.select_columns(["episode_index"]).with_format("numpy")["episode_index"])
    source_episodes = sorted(set(ep_col.tolist()))
    if episodes is not None:
        unknown = sorted(set(episodes) - set(source_episodes))
        if unknown:
            raise ValueError(f"episodes {unknown} are not in {str(src_root)!r} (it has {len(source_episodes)})")
        source_episodes = sorted(set(episodes))
    features, src_videos, use_videos = _output_features(src.meta.features, DEFAULT_KEYS, use_videos)
    if dst_root.is_dir():
        dst_root.rmdir()
    dst = LeRobotDataset.create(
        dst_repo_id or f"{src_repo_id}_filtered",
        src.fps,
        features,
        root=dst_root,
        robot_type=src.meta.robot_type,
        use_videos=use_videos,
    )
    raw = src.hf_dataset.with_format(None)
    tasks = {int(i): str(t) for t, i in zip(src.meta.tasks.index, src.meta.tasks["task_index"], strict=True)}
    log = {e["episode_index"]: e for e in read_episode_log(src_root)}
    summary = {
        "threshold_deg": threshold_deg,
        "repo_id": dst.repo_id,
        "root": str(dst_root),
        "video": use_videos,
        "src_frames": int(np.isin(ep_col, source_episodes).sum()),  # of the episodes taken
        "kept_frames": 0,
        "episodes": [],
    }
    new_log = []
    from tqdm import tqdm

    try:
        for ep in tqdm(source_episodes, desc=f"filter {src_root.name}", unit="episode"):
            rows = np.flatnonzero((ep_col == ep) & mask)
            total = int((ep_col == ep).sum())
            if len(rows) < min_frames:
                summary["episodes"].append({"src_episode": ep, "kept": int(len(rows)), "of": total, "dropped": True})
                continue
            for r in rows:
                # Image datasets: read the stored PNGs straight from the table (LeRobot's __getitem__ turns
                # them into float CHW tensors, several times slower here); videos need LeRobot's decoder.
                item = src[int(r)] if src_videos else raw[int(r)]
                task = item["task"] if src_videos else tasks[int(item["task_index"])]
                dst.add_frame(_frame(item, features, task))
            dst.save_episode()
            summary["kept_frames"] += int(len(rows))
            summary["episodes"].append({"src_episode": ep, "kept": int(len(rows)), "of": total})
            if ep in log:
                new_log.append({**log[ep], "episode_index": len(new_log), "src_episode": ep, "frames": int(len(rows))})
    except BaseException:
        if dst.has_pending_frames():
            dst.clear_episode_buffer()
        raise
    finally:
        dst.finalize()
    _write_sidecars(src_root, dst_root, dst.repo_id, new_log, summary, src.fps)
    return summary


def _output_features(src_features: dict, default_keys, use_videos: bool | None) -> tuple[dict, bool, bool]:
    """The filtered dataset's features (the source's, images stored as ``use_videos`` says; None: as the source),
    whether the source stores video, and whether the output does."""
    features = {k: dict(v) for k, v in src_features.items() if k not in default_keys}
    src_videos = any(v["dtype"] == "video" for v in features.values())
    use_videos = src_videos if use_videos is None else bool(use_videos)
    for ft in features.values():
        if ft["dtype"] in ("image", "video") and ft["dtype"] != ("video" if use_videos else "image"):
            ft["dtype"] = "video" if use_videos else "image"
            ft.pop("info", None)  # codec facts of the source's videos; LeRobot writes the new ones
    return features, src_videos, use_videos


def _frame(item: dict, features: dict, task: str) -> dict:
    """One source row as ``add_frame`` takes it: images HWC uint8, the rest in its feature's dtype."""
    frame = {"task": task}
    for k, ft in features.items():
        v = item[k]
        if ft["dtype"] in ("image", "video"):
            frame[k] = _to_hwc_uint8(v)
        else:
            frame[k] = (v.numpy() if hasattr(v, "numpy") else np.asarray(v, dtype=ft["dtype"])).astype(ft["dtype"])
    return frame


def _write_sidecars(src_root: Path, dst_root: Path, repo_id: str, new_log: list[dict], summary: dict,
                    fps: int) -> None:
    """The BioTip parameters and the per-episode log carried over, and the dataset card saying what was kept."""
    from lerobot_dextac.datasets.card import write_card
    from lerobot_dextac.datasets.schema import BIOTIP_META, EPISODES_META

    if (src_root / BIOTIP_META).is_file():
        (dst_root / BIOTIP_META).write_text((src_root / BIOTIP_META).read_text())
    if new_log:
        (dst_root / EPISODES_META).write_text("".join(json.dumps(e) + "\n" for e in new_log))
    write_card(
        dst_root,
        repo_id=repo_id,
        episodes=new_log or None,
        notes=f"Filtered with the DexTac sample filter: frames whose largest joint change "
        f"|action - state| is below {summary['threshold_deg']} deg were dropped "
        f"({summary['kept_frames']} of {summary['src_frames']} frames kept). Timestamps are re-indexed "
        f"at {fps} Hz, so they no longer equal the recording time.",
    )
