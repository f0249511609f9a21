"""Reaches into LeRobot's dataset reader, writer, stats and aggregation.

The table of every reach, with its upstream fix: :mod:`lerobot_dextac.lerobot_compat`.
"""

from __future__ import annotations

import contextlib
import functools
import logging
from pathlib import Path

logger = logging.getLogger(__name__)


_FAST_QUERIES = False


def install_fast_chunk_queries() -> bool:
    """Use :func:`lerobot_dextac.lerobot_compat.delta_query.query_hf_dataset` in LeRobot's dataset reader (once).
    Returns False, keeping LeRobot's method, if the reader is not the one this was written for."""
    global _FAST_QUERIES
    if _FAST_QUERIES:
        return True
    try:
        from lerobot.datasets.dataset_reader import DatasetReader
    except ImportError:
        return False
    from lerobot_dextac.lerobot_compat.delta_query import query_hf_dataset

    original = getattr(DatasetReader, "_query_hf_dataset", None)
    if original is None or original.__code__.co_varnames[:2] != ("self", "query_indices"):
        logger.warning("lerobot_dextac: LeRobot's DatasetReader changed; keeping its own chunk query")
        return False
    DatasetReader._query_hf_dataset_lerobot = original
    DatasetReader._query_hf_dataset = query_hf_dataset
    _FAST_QUERIES = True
    logger.info("lerobot_dextac: column-first action-chunk queries installed in LeRobot's dataset reader")
    return True


class _WithImages:
    """``dst_meta`` as ``aggregate_data`` sees it: every attribute LeRobot's, ``image_keys`` non-empty."""

    def __init__(self, meta):
        self._meta = meta

    def __getattr__(self, name):
        return ["<array features>"] if name == "image_keys" else getattr(self._meta, name)


def aggregate_datasets(*args, **kwargs):
    """LeRobot's ``aggregate_datasets``, its data files copied through ``datasets`` with the features schema
    (the path LeRobot takes for image datasets), so 2-D array features survive in video datasets too; then
    :func:`fix_episode_meta_locations` on the result, so that it can be aggregated again."""
    import inspect

    from lerobot.datasets import aggregate

    original = aggregate.aggregate_data

    def aggregate_data(src_meta, dst_meta, *a, **kw):
        return original(src_meta, _WithImages(dst_meta), *a, **kw)

    bound = inspect.signature(aggregate.aggregate_datasets).bind(*args, **kwargs)
    aggregate.aggregate_data = aggregate_data
    try:
        result = aggregate.aggregate_datasets(*args, **kwargs)
    finally:
        aggregate.aggregate_data = original
    root = bound.arguments.get("aggr_root")
    if root is not None:
        fix_episode_meta_locations(Path(root))
    return result


def fix_episode_meta_locations(root: Path) -> int:
    """Make each row of ``meta/episodes/*.parquet`` name the file it sits in; returns the rows changed.

    LeRobot 0.6.1's ``aggregate_metadata`` sets ``meta/episodes/{chunk,file}_index`` to the source's own file
    index plus an offset *before* ``append_or_create_parquet_file`` decides where the rows go; when a source
    kept one metadata file per episode (our demos, which save each episode durably) and the rows are appended
    into one destination file, the indices name files that do not exist, and aggregating that dataset again
    fails (FileNotFoundError on ``meta/episodes/chunk-000/file-001.parquet``). Upstream fix: set the two
    columns from the chunk and file that ``append_or_create_parquet_file`` returns."""
    import pandas as pd

    changed = 0
    for path in sorted(Path(root).glob("meta/episodes/chunk-*/file-*.parquet")):
        chunk, file = int(path.parent.name.split("-")[1]), int(path.stem.split("-")[1])
        df = pd.read_parquet(path)
        wrong = (df["meta/episodes/chunk_index"] != chunk) | (df["meta/episodes/file_index"] != file)
        if wrong.any():
            changed += int(wrong.sum())
            df["meta/episodes/chunk_index"] = chunk
            df["meta/episodes/file_index"] = file
            tmp = path.with_suffix(".parquet.tmp")
            df.to_parquet(tmp, index=False)
            tmp.replace(path)  # atomic: a stop leaves the old file or the new one
    return changed


_STATS_STATE = (
    "_count",
    "_mean",
    "_mean_of_squares",
    "_min",
    "_max",
    "_histograms",
    "_bin_edges",
    "_num_quantile_bins",
    "_quantile_list",
)
_STATS_METHODS = ("_adjust_histograms", "_update_histograms", "_compute_quantiles")


@functools.cache
def counting_quantile_stats():
    """LeRobot's ``RunningQuantileStats`` with uint8 pixels counted per value
    (:mod:`lerobot_dextac.datasets.pixel_stats`): the same statistics, bit for bit, without its per-pixel
    reductions and sorts. Anything else (floats, more pixels than a float32 sum holds exactly) takes
    LeRobot's own update, with each column's histogram one binary search and its quantiles one cumulative
    sum (:mod:`lerobot_dextac.datasets.column_stats`). Its histogram re-binning, when a range widens, is
    vectorised. None when LeRobot's class does not keep the state this was written for."""
    import numpy as np
    from lerobot.datasets.compute_stats import RunningQuantileStats

    from lerobot_dextac.datasets import column_stats, pixel_stats

    probe = RunningQuantileStats()
    if not (set(_STATS_STATE) <= set(vars(probe)) and all(callable(getattr(probe, m, None)) for m in _STATS_METHODS)):
        return None

    class CountingQuantileStats(RunningQuantileStats):
        def update(self, batch: np.ndarray) -> None:
            pixels = batch.reshape(-1, batch.shape[-1])
            if (
                pixels.dtype != np.uint8
                or not 2 <= len(pixels) <= pixel_stats.EXACT_SUM_MAX_PIXELS
                or (self._count and self._mean.size != pixels.shape[1])
            ):
                return super().update(batch)
            counts = pixel_stats.channel_value_counts(pixels)
            lo, hi = pixel_stats.value_range(counts)
            mean = pixel_stats.float32_mean(counts)
            # LeRobot's own expression: this float32 sum rounds, in numpy's order.
            mean_of_squares = np.mean(pixels.astype(np.float32) ** 2, axis=0)
            if self._count == 0:
                self._mean, self._mean_of_squares, self._min, self._max = mean.copy(), mean_of_squares.copy(), lo, hi
                self._histograms = [np.zeros(self._num_quantile_bins) for _ in range(len(lo))]
                self._bin_edges = [
                    np.linspace(lo[i] - 1e-10, hi[i] + 1e-10, self._num_quantile_bins + 1) for i in range(len(lo))
                ]
            else:
                widened = bool(np.any(hi > self._max) or np.any(lo < self._min))
                self._max, self._min = np.maximum(self._max, hi), np.minimum(self._min, lo)
                if widened:
                    self._adjust_histograms()
            self._count += len(pixels)
            weight = len(pixels) / self._count
            self._mean += (mean - self._mean) * weight
            self._mean_of_squares += (mean_of_squares - self._mean_of_squares) * weight
            for i, channel in enumerate(counts):
                self._histograms[i] += pixel_stats.histogram(channel, self._bin_edges[i])

        def _adjust_histograms(self) -> None:
            for i, (hist, edges) in enumerate(zip(self._histograms, self._bin_edges, strict=True)):
                padding = (self._max[i] - self._min[i]) * 1e-10
                new_edges = np.linspace(self._min[i] - padding, self._max[i] + padding, self._num_quantile_bins + 1)
                self._histograms[i] = pixel_stats.rebin_histogram(hist, edges, new_edges)
                self._bin_edges[i] = new_edges

        def _update_histograms(self, batch: np.ndarray) -> None:
            for i, (hist, edges) in enumerate(zip(self._histograms, self._bin_edges, strict=True)):
                if np.isfinite(edges[-1] - edges[0]):
                    hist += column_stats.column_histogram(batch[:, i], edges)
                else:  # NaN or infinite edges: np.histogram's own rules (and errors)
                    hist += np.histogram(batch[:, i], bins=edges)[0]

        def _compute_quantiles(self) -> list[np.ndarray]:
            targets = np.array([q * self._count for q in self._quantile_list])
            columns = [
                column_stats.histogram_quantiles(h, e, targets)
                for h, e in zip(self._histograms, self._bin_edges, strict=True)
            ]
            values = np.stack([v for v, _ in columns], axis=1)  # (quantiles, columns)
            interpolated = np.stack([m for _, m in columns], axis=1)
            # LeRobot gathers numpy scalars per quantile: float64 if one was interpolated, else the edges' dtype.
            edge_dtype = self._bin_edges[0].dtype
            return [
                row if mask.any() else row.astype(edge_dtype) for row, mask in zip(values, interpolated, strict=True)
            ]

    return CountingQuantileStats


def blocking_streaming_encoder(fps: int, rgb_encoder, depth_encoder, queue_maxsize: int, encoder_threads):
    """LeRobot's ``StreamingVideoEncoder`` whose ``feed_frame`` waits for room in the camera's queue where
    LeRobot's drops the frame after 0.1 s (its other methods as they are). For a simulated recording,
    which can wait: a dropped frame shifts the rest of that episode's video one frame against the data."""
    import queue as queue_module

    from lerobot.datasets.video_utils import StreamingVideoEncoder

    class BlockingStreamingVideoEncoder(StreamingVideoEncoder):
        def feed_frame(self, video_key, image) -> None:
            frames, thread = self._frame_queues.get(video_key), self._threads.get(video_key)
            while self._episode_active and frames is not None and thread.is_alive():
                try:
                    frames.put(image, timeout=1.0)
                    return
                except queue_module.Full:
                    continue
            super().feed_frame(video_key, image)  # LeRobot's errors: no episode, or a dead encoder thread

    return BlockingStreamingVideoEncoder(
        fps=fps,
        rgb_encoder=rgb_encoder,
        depth_encoder=depth_encoder,
        queue_maxsize=queue_maxsize,
        encoder_threads=encoder_threads,
    )


@contextlib.contextmanager
def _frames_never_dropped():
    """Within the block, every ``LeRobotDataset`` built with ``streaming_encoding`` encodes with
    :func:`blocking_streaming_encoder`."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset
    from lerobot.datasets.video_utils import StreamingVideoEncoder

    original = LeRobotDataset.__dict__.get("_build_streaming_encoder")
    if not isinstance(original, staticmethod) or not {"_frame_queues", "_threads", "_episode_active"} <= set(
        vars(StreamingVideoEncoder(fps=30))
    ):
        logger.warning("lerobot_dextac: LeRobot's streaming encoder changed; it may drop frames that wait 0.1 s")
        yield
        return

    def build(fps, rgb_encoder, depth_encoder, encoder_queue_maxsize, encoder_threads):
        return blocking_streaming_encoder(fps, rgb_encoder, depth_encoder, encoder_queue_maxsize, encoder_threads)

    LeRobotDataset._build_streaming_encoder = staticmethod(build)
    try:
        yield
    finally:
        LeRobotDataset._build_streaming_encoder = original


@contextlib.contextmanager
def fast_episode_writes():
    """Within the block, LeRobot's writer (``save_episode``, ``LeRobotDataset.resume``) reads the episode
    metadata without its stats columns and embeds an episode's images in one ``datasets`` call: the same
    tables and files, about 1.5 s less per saved episode of a DexTac dataset (see the table above). Its
    running statistics (the streaming encoder's per-frame image stats among them) are
    :func:`counting_quantile_stats`: the same figures. Its streaming encoder waits for the codec instead of
    dropping frames (:func:`blocking_streaming_encoder`). Each part is left as LeRobot's when LeRobot's
    code is not the one it was written for."""
    from lerobot.datasets import compute_stats, dataset_metadata, dataset_writer, io_utils

    targets = [(dataset_metadata, "load_episodes"), (dataset_writer, "load_episodes"), (dataset_writer, "embed_images")]
    if not all(getattr(m, n, None) is getattr(io_utils, n, object()) for m, n in targets):
        logger.warning("lerobot_dextac: LeRobot's dataset writer changed; keeping its episode metadata reads")
        yield
        return

    def load_episodes(local_dir: Path):
        import pyarrow.parquet as pq

        paths = sorted((Path(local_dir) / io_utils.EPISODES_DIR).glob("*/*.parquet"))
        if not paths:
            return io_utils.load_episodes(local_dir)  # LeRobot's own error
        # The columns LeRobot's load_episodes keeps: all but stats/* (the same in every file it writes).
        keep = [n for n in pq.read_schema(paths[0]).names if not n.startswith("stats/")]
        with io_utils.SuppressProgressBars():
            return io_utils.Dataset.from_parquet([str(p) for p in paths], columns=keep)

    def embed_images(dataset):
        fmt = dataset.format
        dataset = dataset.with_format("arrow").map(io_utils.embed_table_storage, batched=True)
        return dataset.with_format(**fmt)

    replaced = {"load_episodes": load_episodes, "embed_images": embed_images}
    counting = counting_quantile_stats()
    if counting is None:
        logger.warning("lerobot_dextac: LeRobot's RunningQuantileStats changed; keeping its per-pixel image stats")
    elif compute_stats.RunningQuantileStats is counting.__base__:
        targets.append((compute_stats, "RunningQuantileStats"))  # looked up there by the encoder threads
        replaced["RunningQuantileStats"] = counting
    saved = [(m, n, getattr(m, n)) for m, n in targets]
    for m, n in targets:
        setattr(m, n, replaced[n])
    try:
        with _frames_never_dropped():
            yield
    finally:
        for m, n, original in saved:
            setattr(m, n, original)
