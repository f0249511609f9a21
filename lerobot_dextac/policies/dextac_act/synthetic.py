"""Small synthetic DexTac datasets (feature contract of ``lerobot_dextac.features``) for tests and the
policy benchmark. The data are learnable and contact-coupled: each finger's force ramps during a
contact phase and its two tactile images brighten with that force (a blob whose position follows the
CoP), so a policy that reads the tactile images can predict F_d and C_d.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    FINGERS,
    FIXED_CAMERA,
    FPS,
    N_FORCES,
    N_JOINTS,
    STATE_KEYS,
    STEREO_SIDES,
    tactile_camera,
)


def dextac_dataset_features(
    image_hw: tuple[int, int],
    cameras: tuple[str, ...] = CAMERAS,
    state_keys: tuple[str, ...] = STATE_KEYS,
    action_keys: tuple[str, ...] = ACTION_KEYS,
) -> dict:
    h, w = image_hw
    features = {
        "observation.state": {"dtype": "float32", "shape": (len(state_keys),), "names": list(state_keys)},
        "action": {"dtype": "float32", "shape": (len(action_keys),), "names": list(action_keys)},
    }
    for cam in cameras:
        features[f"observation.images.{cam}"] = {
            "dtype": "image",
            "shape": (h, w, 3),
            "names": ["height", "width", "channels"],
        }
    return features


def _episode(rng: np.random.Generator, n_frames: int, image_hw: tuple[int, int]):
    h, w = image_hw
    t = np.arange(n_frames) / FPS
    phase = rng.uniform(0, 2 * np.pi, N_JOINTS)
    q = 0.4 + 0.3 * np.sin(2 * np.pi * 0.5 * t[:, None] + phase[None, :])  # rad
    contact = np.clip((t - t[-1] * 0.3) / (t[-1] * 0.4 + 1e-9), 0.0, 1.0)  # 0 -> 1 ramp
    force_peak = rng.uniform(1.0, 3.0, N_FORCES)
    force = contact[:, None] * force_peak[None, :]  # N
    cop = np.stack(
        [2.0 * np.sin(2 * np.pi * 0.3 * t + i) * contact for i in range(2 * len(FINGERS))], axis=1
    )  # mm
    yy, xx = np.mgrid[0:h, 0:w]
    frames = []
    for i in range(n_frames):
        images = {}
        rgb = np.zeros((h, w, 3), np.uint8)
        rgb[..., 0] = np.uint8(255 * (0.5 + 0.5 * np.sin(xx / w * 6 + q[i, 0] * 4)))
        rgb[..., 1] = np.uint8(255 * (0.5 + 0.5 * np.cos(yy / h * 6 + q[i, 4] * 4)))
        rgb[..., 2] = np.uint8(127 * (1 + contact[i]))
        images[FIXED_CAMERA] = rgb
        for fi, finger in enumerate(FINGERS):
            cx = w / 2 + cop[i, 2 * fi] * w / 10
            cy = h / 2 + cop[i, 2 * fi + 1] * h / 10
            blob = np.exp(-((xx - cx) ** 2 + (yy - cy) ** 2) / (2 * (0.12 * w) ** 2))
            for side in STEREO_SIDES:
                img = np.full((h, w, 3), 40, np.float64)
                img += (180 * force[i, fi] / 3.0) * blob[..., None]
                images[tactile_camera(finger, side)] = np.clip(img, 0, 255).astype(np.uint8)
        state = np.concatenate([q[i], force[i], cop[i]]).astype(np.float32)
        # Taught target: joint positions a few frames ahead, measured force/CoP.
        j = min(i + 3, n_frames - 1)
        action = np.concatenate([q[j], force[j], cop[j]]).astype(np.float32)
        frames.append((state, action, images))
    return frames


def make_synthetic_dextac_dataset(
    root: str | Path,
    repo_id: str = "local/dextac_synthetic",
    n_episodes: int = 3,
    n_frames: int = 30,
    image_hw: tuple[int, int] = (48, 64),
    cameras: tuple[str, ...] = CAMERAS,
    state_keys: tuple[str, ...] = STATE_KEYS,
    action_keys: tuple[str, ...] = ACTION_KEYS,
    seed: int = 0,
):
    """Write a LeRobotDataset v3 (PNG image features, no video) under ``root``; returns it."""
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    features = dextac_dataset_features(image_hw, cameras, state_keys, action_keys)
    dataset = LeRobotDataset.create(
        repo_id=repo_id, fps=FPS, features=features, root=root, robot_type="gex_dextac", use_videos=False
    )
    rng = np.random.default_rng(seed)
    for _ in range(n_episodes):
        for state, action, images in _episode(rng, n_frames, image_hw):
            frame = {
                "observation.state": state[: len(state_keys)],
                "action": action[: len(action_keys)],
                "task": "press the syringe",
            }
            for cam in cameras:
                frame[f"observation.images.{cam}"] = images[cam]
            dataset.add_frame(frame)
        dataset.save_episode()
    dataset.finalize()
    return dataset
