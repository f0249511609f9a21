"""lerobot-dextac-demos writes through LeRobot's writer with two of its metadata overheads removed
(``lerobot_compat.fast_episode_writes``): the files must be the ones LeRobot's own code writes."""

import json

import pyarrow.parquet as pq

from lerobot_dextac.recording.demos import record_size


def _tables(root):
    files = sorted(p.relative_to(root) for p in root.rglob("*.parquet"))
    return files, {f: pq.read_table(root / f) for f in files}


def test_fast_episode_writes_write_lerobots_files(tmp_path):
    kwargs = dict(size_ml=30, episodes=2, repo_id="local/fast", image_hw=(48, 64), seed=3, start="grasped",
                  max_frames=8, use_videos=False)  # PNG: embed_images has images to embed
    record_size(root=tmp_path / "fast", **kwargs)
    record_size.__wrapped__(root=tmp_path / "stock", **kwargs)  # without the decorator: LeRobot's own reads
    (fast_files, fast), (stock_files, stock) = _tables(tmp_path / "fast"), _tables(tmp_path / "stock")
    # One data and one episode-metadata file per episode (each episode is closed before the next), the tasks.
    assert fast_files == stock_files and len(fast_files) == 5, fast_files
    for f in fast_files:
        assert fast[f].equals(stock[f]), f
    data = fast[next(f for f in fast_files if f.parts[0] == "data")]
    assert data.schema.field("observation.images.fixed_rgb").type.num_fields == 2  # PNG bytes embedded
    assert all(b is not None for b in data.column("observation.images.fixed_rgb").combine_chunks().field("bytes"))
    for name in ("info.json", "stats.json"):
        assert json.loads((tmp_path / "fast" / "meta" / name).read_text()) == json.loads(
            (tmp_path / "stock" / "meta" / name).read_text()), name


def test_fast_episode_writes_keep_lerobots_streamed_video_and_stats(tmp_path):
    # Video, encoded while recording: LeRobot's encoder threads compute each camera's image stats frame by
    # frame; within fast_episode_writes they count pixel values instead (datasets/pixel_stats.py).
    from lerobot_dextac.recording.demos import DemosVideoEncoderConfig

    kwargs = dict(size_ml=30, episodes=2, repo_id="local/fast", image_hw=(48, 64), seed=3, start="grasped",
                  max_frames=8, use_videos=True, streaming_encoding=True, rgb_encoder=DemosVideoEncoderConfig(),
                  encoder_threads=1)
    record_size(root=tmp_path / "fast", **kwargs)
    record_size.__wrapped__(root=tmp_path / "stock", **kwargs)
    (fast_files, fast), (_, stock) = _tables(tmp_path / "fast"), _tables(tmp_path / "stock")
    for f in fast_files:
        assert fast[f].equals(stock[f]), f
    stats = json.loads((tmp_path / "fast" / "meta" / "stats.json").read_text())
    assert stats == json.loads((tmp_path / "stock" / "meta" / "stats.json").read_text())
    # Every pixel of every streamed frame counted (LeRobot's streamed image stats count pixels).
    assert stats["observation.images.fixed_rgb"]["count"] == [2 * 8 * 48 * 64]
    videos = sorted(p.relative_to(tmp_path / "fast") for p in (tmp_path / "fast").rglob("*.mp4"))
    assert len(videos) == 2 * 7, videos  # one file per camera and episode (each episode is closed)
    for v in videos:
        assert (tmp_path / "fast" / v).read_bytes() == (tmp_path / "stock" / v).read_bytes(), v
