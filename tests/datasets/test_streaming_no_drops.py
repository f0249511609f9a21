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
