"""Every place the plugin reaches past LeRobot's public API (LeRobot 0.6.1), with the upstream change that
would remove it. Nothing else in the package patches, walks into or imports private LeRobot names;
each function checks the layout it was written for and falls back (or says so) when LeRobot moves on.

| reach | why | upstream change that removes it |
|---|---|---|
| :func:`install_fast_chunk_queries`: replaces ``DatasetReader._query_hf_dataset`` when a ``dextac_act`` policy is built (``--policy.fast_chunk_queries=false`` keeps LeRobot's); keys it cannot serve go to LeRobot's method | ``hf_dataset[key][indices]`` (a ``datasets`` 4.x ``Column``) formats whole rows, so an ACT chunk decodes the marker clouds of 100 frames: training on a DexTac video dataset runs at 0.2x (3.7 s of data loading per batch of 8), with PNG images 37 s per batch; column-first 1 ms per chunk | select the queried column first (``hf_dataset.select_columns([key])[indices]``) in ``_query_hf_dataset`` (or make ``datasets``' ``Column.__getitem__`` format one column) |
| :func:`eval_output_dir`: reads ``cfg.output_dir`` of ``lerobot_eval.eval_main`` up the call stack | envs get no run folder for their per-episode outcome records (only a fallback: ``--env.outcome_dir`` and ``$DEXTAC_OUTCOME_DIR`` come first) | pass ``output_dir`` to ``EnvConfig.create_envs`` / ``make_env`` |
| :func:`lazy_async_vector_env`: imports ``lerobot.envs.utils._LazyAsyncVectorEnv`` | our ``create_envs`` must build the same lazy forkserver vector env LeRobot's own envs get | export it (or a ``make_vector_env(fns, async_)`` helper) from ``lerobot.envs.utils`` |
| :func:`listen_for_episode_announcements`: matches lerobot-record's ``"Recording episode N"`` log line | a simulated teaching session must start the next demonstration when lerobot-record starts an episode; the robot is told nothing else. If the line is never seen, a session that has held a finished demonstration for 20 s warns once, naming `--teleop.hold_frames` / `--teleop.new_demo_after_pause_s` | an episode-start hook on ``Robot`` / ``Teleoperator`` (e.g. ``on_episode_start(index)``) called by ``record_loop`` |
| :func:`replace_action_stats`: writes ``dataset_meta.stats["action"]`` from the policy constructor | lerobot-train normalises the action with the dataset's absolute-joint stats; ``dextac_act`` predicts [Δq, F, CoP] and needs their stats on every path (train, fine-tune, eval) | let a policy declare the stats of its targets (a ``PreTrainedPolicy.target_stats(dataset_meta)`` hook used by ``make_pre_post_processors``) |
| :func:`set_port_baudrate`, :func:`release_port_lock`: ``port_handler.baudrate`` and ``is_using`` of the Dynamixel SDK | the SDK opens the port at the handler's stored rate, and a transfer that raised leaves its lock set, so a torque-off after a failure would be refused | a ``baudrate`` argument to ``DynamixelMotorsBus.connect`` and a lock reset on error in ``MotorsBus`` |
| :func:`aggregate_datasets`: LeRobot's ``aggregate_datasets`` with ``aggregate_data`` told the data holds images | for a dataset without PNG images (video, the demos' default) LeRobot copies the data files through pandas, which cannot write the (415, 3) marker-cloud arrays (``ArrowTypeError``); its image path reads and writes them through ``datasets`` with the features schema. (``convert_image_to_video_dataset`` has the same pandas round trip) | use the ``datasets`` read/write with ``hf_features`` for every dataset in ``aggregate_data`` (and in ``dataset_tools._copy_data_without_images``) |
| :func:`fast_episode_writes` (around ``lerobot-dextac-demos``' writing): ``load_episodes`` of ``dataset_metadata``/``dataset_writer`` reads only the columns it keeps, and ``embed_images`` of ``dataset_writer`` embeds a whole episode in one call | ``load_episodes`` loads every ``stats/*`` column through ``datasets`` and then drops them: building the ``Features`` of about 200 per-element stats columns of the marker clouds is 1.3 s of every ``LeRobotDataset.resume``. ``embed_images`` maps ``embed_table_storage`` row by row, which rebuilds the ``Features`` of the whole schema per frame (about 10 ms), with or without images. Same tables, same files | ``load_nested_dataset(..., columns=...)`` from ``load_episodes``; ``map(embed_table_storage, batched=True)`` (or skip it when the features hold no image) |
| :func:`counting_quantile_stats` (installed by ``fast_episode_writes``): a subclass of ``compute_stats.RunningQuantileStats`` that sets its private running state from uint8 value counts and re-bins its histograms vectorised | the streaming encoder updates one per camera with every frame: 3 ms of numpy per 96x128 image, 23 ms of CPU per DexTac frame (7 cameras), twice the AV1 encoding; the Python loop over 5000 bins per re-binning. The same stats, bit for bit | count uint8 pixels per value in ``RunningQuantileStats.update`` (``np.bincount``) and vectorise ``_adjust_histograms`` |
| :func:`blocking_streaming_encoder` (built by ``LeRobotDataset._build_streaming_encoder`` within ``fast_episode_writes``): ``StreamingVideoEncoder.feed_frame`` puts into its private per-camera queue without a timeout | LeRobot drops a frame that waits 0.1 s for a full encoder queue and only logs it: every later frame of that video then sits one step early against the data. A simulation can wait for its encoder | a ``drop_frames_when_behind: bool`` (``encoder_queue_timeout_s``) option of ``StreamingVideoEncoder`` / ``LeRobotDataset.create`` |
| :func:`add_views_to_live_display`: reads ``log_rerun_data.blueprint`` | ``--display_data`` lays out the images and scalars it logs and nothing else; the robot's 3-D marker clouds need their views added to that layout | a hook for a robot to contribute rerun views (or ``log_rerun_data`` accepting extra views) |
"""

from __future__ import annotations

import contextlib
import functools
import logging
import re
import sys
from collections.abc import Callable
from pathlib import Path

logger = logging.getLogger(__name__)


# ---- datasets ------------------------------------------------------------------------------------

_FAST_QUERIES = False


def install_fast_chunk_queries() -> bool:
    """Use :func:`lerobot_dextac.datasets.delta_query.query_hf_dataset` in LeRobot's dataset reader (once).
    Returns False, keeping LeRobot's method, if the reader is not the one this was written for."""
    global _FAST_QUERIES
    if _FAST_QUERIES:
        return True
    try:
        from lerobot.datasets.dataset_reader import DatasetReader
    except ImportError:
        return False
    from lerobot_dextac.datasets.delta_query import query_hf_dataset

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
    (the path LeRobot takes for image datasets), so 2-D array features survive in video datasets too."""
    from lerobot.datasets import aggregate

    original = aggregate.aggregate_data

    def aggregate_data(src_meta, dst_meta, *a, **kw):
        return original(src_meta, _WithImages(dst_meta), *a, **kw)

    aggregate.aggregate_data = aggregate_data
    try:
        return aggregate.aggregate_datasets(*args, **kwargs)
    finally:
        aggregate.aggregate_data = original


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


# ---- envs ----------------------------------------------------------------------------------------


def eval_output_dir() -> Path | None:
    """lerobot-eval's ``--output_dir``, read from the ``cfg`` of ``eval_main`` up the call stack (it calls
    ``make_env`` -> ``create_envs``). None outside lerobot-eval."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "eval_main" and "lerobot_eval" in frame.f_code.co_filename:
            out = getattr(frame.f_locals.get("cfg"), "output_dir", None)
            return Path(out) if out else None
        frame = frame.f_back
    return None


def lazy_async_vector_env():
    """LeRobot's lazy forkserver async vector env class (private in 0.6.1)."""
    from lerobot.envs.utils import _LazyAsyncVectorEnv

    return _LazyAsyncVectorEnv


# ---- recording -----------------------------------------------------------------------------------

# lerobot-record announces each episode with log_say(f"Recording episode {n}") -> logging.info, right
# before its record loop. Only that exact wording counts.
_ANNOUNCEMENT = re.compile(r"^Recording episode (\d+)$")


class _EpisodeListener(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.INFO)
        self.callback: Callable[[int], None] | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno != logging.INFO or self.callback is None:
            return
        try:
            match = _ANNOUNCEMENT.match(str(record.getMessage()))
        except Exception:  # a foreign record that cannot be formatted is none of our business
            return
        if match:
            self.callback(int(match.group(1)))


_LISTENER = _EpisodeListener()


def listen_for_episode_announcements(callback: Callable[[int], None]) -> None:
    """Call ``callback(episode_index)`` when lerobot-record starts an episode. Idempotent; re-attaches to
    the root logger (LeRobot's ``init_logging`` clears its handlers)."""
    _LISTENER.callback = callback
    root = logging.getLogger()
    if _LISTENER not in root.handlers:
        root.addHandler(_LISTENER)


def stop_listening_for_episode_announcements() -> None:
    logging.getLogger().removeHandler(_LISTENER)


def add_views_to_live_display(views: list) -> bool:
    """Put ``views`` beside the layout ``lerobot-record --display_data`` sends (LeRobot keeps it on
    ``log_rerun_data.blueprint`` once the first frame is logged). False until that layout exists."""
    import rerun.blueprint as rrb
    from lerobot.utils import rerun_visualization

    theirs = getattr(rerun_visualization.log_rerun_data, "blueprint", None)
    if theirs is None:
        return False
    import rerun as rr

    rr.send_blueprint(rrb.Blueprint(rrb.Horizontal(theirs.root_container, rrb.Grid(*views))))
    return True


# ---- policies ------------------------------------------------------------------------------------


def replace_action_stats(dataset_meta, action_stats: dict) -> None:
    """Put the policy's target stats where lerobot-train's processors read them (in place)."""
    dataset_meta.stats["action"] = action_stats


# ---- motors --------------------------------------------------------------------------------------


def set_port_baudrate(bus, baudrate: int) -> None:
    """The rate the SDK opens the port at (and LeRobot's handshake pings at)."""
    bus.port_handler.baudrate = int(baudrate)


def release_port_lock(bus) -> None:
    """A transfer that raised can leave the SDK's port lock set; every later transfer would be refused."""
    bus.port_handler.is_using = False
