"""``lerobot-dextac-bench --storage=true``: dataset storage, PNG in parquet against LeRobot video settings.

The same demonstrations (deterministic per seed) are recorded once with PNG images and once per video
setting (LeRobot 0.6.1's ``convert_image_to_video_dataset`` fails on the (415, 3) marker columns: its
pandas round trip cannot write 2-D array features). Per setting:
bytes per demonstration (total and per part), whether the tactile marker dots survive the codec
(:func:`lerobot_dextac.tactile.stereo.detect_markers` on each decoded tactile frame against the same
frame from PNG: recall within 0.5 px, dots found that PNG has not, centre shift), the time
``LeRobotDataset`` takes to return one training sample (all seven images decoded), and lerobot-train
samples/s of ``dextac_act`` end to end (and once more on the demos' default storage with LeRobot's own
chunk queries, ``--policy.fast_chunk_queries=false``), all against the PNG baseline of the same run.
Sizes are also given against the layout before marker clouds were stored in 10 um steps (PNG with float32
clouds, recorded in the same run: ``png_float32_clouds``).
"""

from __future__ import annotations

import contextlib
import os
import shutil
import statistics
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path
from unittest import mock

import numpy as np

from lerobot_dextac.bench import check_at_least

# name -> RGBEncoderConfig keyword arguments. "lerobot_default" is LeRobot 0.6.1's (AV1, crf 30, GOP 2).
SETTINGS: dict[str, dict] = {
    "lerobot_default": {},
    "av1_crf30_g10": {"g": 10},  # lerobot-dextac-demos' default (DemosVideoEncoderConfig)
    "av1_crf38_g10": {"crf": 38, "g": 10},
    "h264_crf20_g10": {"vcodec": "h264", "crf": 20, "g": 10, "preset": "veryfast"},
}
DEMOS_DEFAULT = "av1_crf30_g10"
MATCH_PX = 0.5


@dataclass
class StorageBenchOptions:
    """What ``--storage=true`` records and compares with PNG (``--storage_options.*``)."""

    # Demonstrations recorded per storage (30 mL, open start; deterministic per seed: the same frames in each).
    num_episodes: int = 3
    # Seed of the first demonstration (figures: >= 1000).
    first_seed: int = 1000
    # Video settings compared with PNG, e.g. '[lerobot_default,av1_crf30_g10]'; of lerobot_default (LeRobot's
    # AV1 crf 30 GOP 2), av1_crf30_g10 (lerobot-dextac-demos' default), av1_crf38_g10, h264_crf20_g10.
    settings: list[str] = field(default_factory=lambda: list(SETTINGS))
    # lerobot-train steps of dextac_act per storage, for training samples/s (0: skip training).
    train_steps: int = 10
    # Keep the recorded datasets in this folder, and reuse the ones already there (default: a temporary folder).
    keep_dir: Path | None = None

    def __post_init__(self) -> None:
        check_at_least("storage_options.num_episodes", self.num_episodes, 1)
        check_at_least("storage_options.first_seed", self.first_seed, 0)
        check_at_least("storage_options.train_steps", self.train_steps, 0)
        bad = [s for s in self.settings if s not in SETTINGS]
        if bad or not self.settings:
            raise ValueError(f"unknown storage setting(s) {bad or self.settings} in --storage_options.settings; "
                             f"allowed: {list(SETTINGS)}")


def _bytes(root: Path) -> dict[str, int]:
    parts = {p.name: sum(f.stat().st_size for f in p.rglob("*") if f.is_file()) for p in root.iterdir() if p.is_dir()}
    parts["total"] = sum(f.stat().st_size for f in root.rglob("*") if f.is_file())
    return parts


@contextlib.contextmanager
def _float32_cloud_layout():
    """lerobot-dextac-demos storing marker clouds as before the 10 um steps (float32 absolute positions, a
    lost marker at P_i(0)): the baseline "a tenth of today's size" is measured against. Bench only."""
    from lerobot_dextac.datasets import schema
    from lerobot_dextac.recording import demos

    new_features = schema.marker_features

    def features():
        feats = new_features()
        for v in feats.values():
            if v["dtype"] == "int16":
                v.update(dtype="float32", names=["marker", "xyz_mm"])
        return feats

    def encode(cloud_mm, reference_mm):
        cloud = np.asarray(cloud_mm, dtype=np.float32)
        valid = np.isfinite(cloud).all(axis=-1)
        return np.where(valid[..., None], cloud, np.asarray(reference_mm, np.float32)), valid.astype(np.uint8)

    with (
        mock.patch.object(schema, "marker_features", features),
        mock.patch.object(demos, "encode_marker_cloud", encode),
    ):
        yield


def _uint8(chw) -> np.ndarray:
    return (chw.numpy().transpose(1, 2, 0) * 255.0).round().clip(0, 255).astype(np.uint8)


def _readability(png_ds, vid_ds, rows: list[int]) -> dict[str, float]:
    """Marker dots found in the decoded tactile frames, against the PNG frames."""
    from lerobot_dextac.features import TACTILE_CAMERAS
    from lerobot_dextac.tactile.stereo import detect_markers

    ref_n = found = extra = 0
    shifts = []
    for r in rows:
        a, b = png_ds[r], vid_ds[r]
        for cam in TACTILE_CAMERAS:
            key = f"observation.images.{cam}"
            p, v = detect_markers(_uint8(a[key])), detect_markers(_uint8(b[key]))
            ref_n += len(p)
            if len(p) == 0 or len(v) == 0:
                extra += len(v)
                continue
            dist = np.linalg.norm(p[:, None, :] - v[None, :, :], axis=-1)  # (png dots, decoded dots) px
            d = dist.min(axis=1)
            found += int((d <= MATCH_PX).sum())
            shifts.extend(d[d <= MATCH_PX].tolist())
            extra += int((dist.min(axis=0) > MATCH_PX).sum())
    return {
        "markers_per_image_png": ref_n / max(1, len(rows) * len(TACTILE_CAMERAS)),
        "marker_recall": found / max(1, ref_n),
        "markers_extra_fraction": extra / max(1, ref_n),
        "marker_shift_px_median": float(np.median(shifts)) if shifts else float("nan"),
    }


def _sample_ms(ds, rows: list[int]) -> float:
    ds[rows[0]]  # open the decoders
    t = []
    for r in rows:
        t0 = time.perf_counter()
        ds[r]
        t.append(time.perf_counter() - t0)
    return 1000.0 * statistics.median(t)


def run_storage_bench(options: StorageBenchOptions) -> dict:
    from lerobot.configs.video import RGBEncoderConfig
    from lerobot.datasets import LeRobotDataset

    from lerobot_dextac.bench.cli_bench import TrainE2EBenchOptions, _train_once
    from lerobot_dextac.recording.demos import record_size

    keep = Path(options.keep_dir) if options.keep_dir else None
    tmp = Path(tempfile.mkdtemp(prefix="dextac_storage_"))
    base = keep or tmp
    out: dict = {
        "storage.setup": f"{options.num_episodes} demos, 30 mL, open start, seeds {options.first_seed}+, "
        "96x128 images, 7 cameras"
    }
    try:
        png_root = base / "png"
        if not png_root.exists():
            t0 = time.perf_counter()
            record_size(30, options.num_episodes, png_root, "local/png", seed=options.first_seed, use_videos=False)
            out["storage.png.record_s"] = time.perf_counter() - t0
        png = LeRobotDataset("local/png", root=png_root)
        n_demos = png.meta.total_episodes
        rng = np.random.default_rng(0)
        rows = sorted(rng.choice(png.meta.total_frames, size=min(40, png.meta.total_frames), replace=False).tolist())
        png_bytes = _bytes(png_root)
        for k, v in png_bytes.items():
            out[f"storage.png.bytes_per_demo.{k}"] = v / n_demos
        out["storage.png.frames_per_demo"] = png.meta.total_frames / n_demos
        out["storage.png.sample_ms"] = _sample_ms(png, rows)
        # The previous default (PNG, float32 clouds): what "a tenth of today's size" is measured against.
        old_root = base / "png_float32_clouds"
        if not old_root.exists():
            with _float32_cloud_layout():
                record_size(
                    30,
                    options.num_episodes,
                    old_root,
                    "local/png_float32_clouds",
                    seed=options.first_seed,
                    use_videos=False,
                )
        old_bytes = _bytes(old_root)
        for k, v in old_bytes.items():
            out[f"storage.png_float32_clouds.bytes_per_demo.{k}"] = v / n_demos
        out["storage.png.size_vs_png_float32_clouds"] = png_bytes["total"] / old_bytes["total"]
        roots = {"png": png_root}
        for name in options.settings:
            root = base / name
            if not root.exists():  # demonstrations are deterministic per seed: the same frames as png
                t0 = time.perf_counter()
                record_size(
                    30,
                    options.num_episodes,
                    root,
                    f"local/{name}",
                    seed=options.first_seed,
                    use_videos=True,
                    rgb_encoder=RGBEncoderConfig(**SETTINGS[name]),
                )
                out[f"storage.{name}.record_s"] = time.perf_counter() - t0
            vid = LeRobotDataset(f"local/{name}", root=root)
            sizes = _bytes(root)
            for k, v in sizes.items():
                out[f"storage.{name}.bytes_per_demo.{k}"] = v / n_demos
            out[f"storage.{name}.size_vs_png"] = sizes["total"] / png_bytes["total"]
            out[f"storage.{name}.size_vs_png_float32_clouds"] = sizes["total"] / old_bytes["total"]
            for k, v in _readability(png, vid, rows[::2]).items():
                out[f"storage.{name}.{k}"] = v
            out[f"storage.{name}.sample_ms"] = _sample_ms(vid, rows)
            roots[name] = root
        if options.train_steps:

            def train_options(repo_id: str) -> TrainE2EBenchOptions:
                return TrainE2EBenchOptions(repo_id=repo_id, steps=options.train_steps, batch_size=8, num_workers=[0])

            for name, root in roots.items():
                r = _train_once("dextac_act", root, train_options(f"local/{name}"), 0, tmp / f"train_{name}")
                out[f"storage.{name}.train_samples_per_s"] = r["samples_per_s"]
                out[f"storage.{name}.train_data_s"] = r["data_s"]
            # LeRobot's own reader on the demos' default storage: what the column-first queries save.
            r = _train_once("dextac_act", roots.get(DEMOS_DEFAULT, root), train_options("local/stock"), 0,
                            tmp / "train_stock", ("--policy.fast_chunk_queries=false",))
            out["storage.stock_reader.train_samples_per_s"] = r["samples_per_s"]
            out["storage.stock_reader.train_data_s"] = r["data_s"]
            for name in [*roots, "stock_reader"]:
                if name != "png":
                    out[f"storage.{name}.train_vs_png"] = (
                        out[f"storage.{name}.train_samples_per_s"] / out["storage.png.train_samples_per_s"]
                    )
        out["storage.load_avg_1min_after"] = os.getloadavg()[0]
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return out
