"""lerobot-dextac-demos' video encoder waits for a slow codec where LeRobot's drops the frame: a dropped frame
shifts every later frame of the video against the data (lerobot_compat.blocking_streaming_encoder)."""

import time

import av
import numpy as np
import pytest
from lerobot.configs.video import RGBEncoderConfig
from lerobot.datasets import video_utils

from lerobot_dextac.lerobot_compat import blocking_streaming_encoder

FRAMES = 6


@pytest.fixture
def slow_codec(monkeypatch):
    # Each frame takes 0.25 s to reach the codec: past LeRobot's 0.1 s wait for a full queue.
    original = video_utils.Image.fromarray

    def fromarray(*args, **kwargs):
        time.sleep(0.25)
        return original(*args, **kwargs)

    monkeypatch.setattr(video_utils.Image, "fromarray", fromarray)


def _encode(encoder, tmp_path):
    tmp_path.mkdir()
    encoder.start_episode(video_keys=["observation.images.cam"], temp_dir=tmp_path)
    rng = np.random.default_rng(0)
    for _ in range(FRAMES):
        encoder.feed_frame("observation.images.cam", rng.integers(0, 256, size=(16, 16, 3), dtype=np.uint8))
    (path, stats), = encoder.finish_episode().values()
    with av.open(str(path)) as container:
        frames = sum(1 for _ in container.decode(video=0))
    return frames, int(stats["count"][0])


def test_slow_codec_loses_no_frame(tmp_path, slow_codec):
    settings = dict(fps=30, rgb_encoder=RGBEncoderConfig(vcodec="h264", g=2), depth_encoder=None, queue_maxsize=1,
                    encoder_threads=1)
    ours = blocking_streaming_encoder(**settings)
    assert _encode(ours, tmp_path / "ours") == (FRAMES, FRAMES * 16 * 16)
    stock = video_utils.StreamingVideoEncoder(**settings)
    frames, _ = _encode(stock, tmp_path / "stock")
    assert frames < FRAMES  # the control: LeRobot's encoder drops them


@pytest.mark.slow
def test_integrity_check_finds_dropped_video_frames_and_the_demos_drop_none(tmp_path, slow_codec):
    # The same slow codec under a whole recording: LeRobot's own writer (record_size without
    # fast_episode_writes) drops frames once its 30-frame queues are full, and the integrity check names
    # them; lerobot-dextac-demos' writer drops none.
    from lerobot_dextac.datasets.integrity import check_dataset
    from lerobot_dextac.recording.demos import DemosVideoEncoderConfig, record_size

    kwargs = dict(size_ml=30, episodes=1, repo_id="local/drops", image_hw=(48, 64), seed=3, start="grasped",
                  max_frames=40, use_videos=True, streaming_encoding=True, rgb_encoder=DemosVideoEncoderConfig(),
                  encoder_threads=1)

    def video_failures(root):
        return [f for f in check_dataset(root, "local/drops", image_frames_per_episode=0).failures
                if "video frames" in f]

    record_size.__wrapped__(root=tmp_path / "stock", **kwargs)
    stock = video_failures(tmp_path / "stock")
    assert stock and all(f.startswith("episode 0: observation.images.") for f in stock), stock
    record_size(root=tmp_path / "demos", **kwargs)
    assert video_failures(tmp_path / "demos") == []
