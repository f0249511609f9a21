"""What the BioTip's stereo marker tracker adds to the simulated gel: position noise, lost markers in
the contact area, and one frame of latency.

The gel model (:mod:`lerobot_dextac.tactile.gel_model`) gives the true marker cloud. A real BioTip
reports the cloud its stereo tracker found in the last camera frame, so the simulated hand reports:

- **latency**: the cloud of ``latency_frames`` control steps ago (one 30 Hz frame by default: the
  cameras expose a frame, the tracker triangulates it while the next control step runs). The tactile
  images are delayed alike; joints are not (the servos answer within the step).
- **lost markers**: in the contact area (markers the gel moved by more than eq. (2)'s press threshold)
  each marker is lost with probability ``contact_dropout`` per frame and reported as NaN, as the real
  tracker does. The default 0.061 is 1 - 0.939: Marknet, the GelStereo learned marker localiser, finds
  93.9 % of the irregular markers in contact areas (Zhang et al., "Real-Time Marker Localization
  Learning for GelStereo Tactile Sensing", arXiv 2211.13428; contour-based blob detection found 51.6 %,
  ``--sweep=marker_dropout=0.48`` models that). Markers outside contact keep their round shape and are
  not dropped.
- **position noise**: each found marker's triangulated position gets zero-mean Gaussian noise of
  ``position_noise_mm`` per axis. No published per-marker noise figure for GelStereo sensors was found;
  0.01 mm is our estimate (a tenth of a pixel of centroid noise at roughly 0.05 mm per pixel of a
  640x480 tactile image, doubled for the depth of a short-baseline stereo pair). It sits at a fifth of
  eq. (2)'s 0.05 mm press threshold, so noise alone almost never marks a marker pressed; from about
  0.02 mm on, noise-pressed markers pull the CoP towards the dome centre (``--sweep=marker_noise_mm=...``
  measures what that does to the task).

Noise is drawn from the episode's seed, so every seed is repeatable. ``enabled=False`` gives the ideal
sensor: the true cloud of this step.
"""

from __future__ import annotations

from collections import deque
from dataclasses import dataclass

import numpy as np

from lerobot_dextac.tactile.biotip import PRESS_THRESHOLD_MM

MAX_LATENCY_FRAMES = 5


@dataclass
class MarkerTrackingSettings:
    """How far the simulated BioTip readout is from ideal (see the module doc for the figures)."""

    enabled: bool = True  # False: ideal sensing (true marker cloud, no noise, no dropout, no delay)
    position_noise_mm: float = 0.01  # std of a tracked marker's position, per axis, mm
    contact_dropout: float = 0.061  # share of contact-area markers lost per frame (Marknet finds 93.9 %)
    latency_frames: int = 1  # control steps (1/30 s) between the camera frame and the reading

    def validate(self) -> None:
        if not (np.isfinite(self.position_noise_mm) and 0.0 <= self.position_noise_mm <= 0.5):
            raise ValueError(f"position_noise_mm must be in [0, 0.5] mm, got {self.position_noise_mm!r}")
        if not (np.isfinite(self.contact_dropout) and 0.0 <= self.contact_dropout <= 0.9):
            raise ValueError(f"contact_dropout must be in [0, 0.9] (a share of markers), got {self.contact_dropout!r}")
        if not (isinstance(self.latency_frames, (int, np.integer)) and 0 <= self.latency_frames <= MAX_LATENCY_FRAMES):
            raise ValueError(
                f"latency_frames must be an integer in [0, {MAX_LATENCY_FRAMES}], got {self.latency_frames!r}"
            )


class MarkerTracker:
    """Turns each step's true clouds into what the tracker reports (per finger, (N, 3) mm, NaN = lost)."""

    def __init__(self, settings: MarkerTrackingSettings, references_mm: dict[str, np.ndarray], seed: int):
        settings.validate()
        self.settings = settings
        self.references_mm = references_mm
        self._rng = np.random.default_rng([int(seed), 0x7AC])  # its own stream: the teacher's draws stay put
        delay = settings.latency_frames if settings.enabled else 0
        self._history: deque[tuple[dict, dict]] = deque(maxlen=delay + 1)

    def observe(self, true_clouds: dict[str, np.ndarray]) -> None:
        """Record this control step's camera frame (call once per step, and once at reset)."""
        if self.settings.enabled:
            tracked = {f: self._track(cloud, self.references_mm[f]) for f, cloud in true_clouds.items()}
        else:
            tracked = true_clouds
        while len(self._history) < self._history.maxlen - 1:  # at reset the cameras showed the rest pose a while
            self._history.append((true_clouds, tracked))
        self._history.append((true_clouds, tracked))

    def reading(self) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """(true clouds of the frame being reported, for the images; tracked clouds, NaN where lost)."""
        return self._history[0]

    def _track(self, cloud: np.ndarray, reference: np.ndarray) -> np.ndarray:
        s = self.settings
        out = (
            cloud + self._rng.normal(0.0, s.position_noise_mm, cloud.shape) if s.position_noise_mm > 0 else cloud.copy()
        )
        if s.contact_dropout > 0:
            in_contact = np.linalg.norm(cloud - reference, axis=1) > PRESS_THRESHOLD_MM
            lost = in_contact & (self._rng.random(len(cloud)) < s.contact_dropout)
            out[lost] = np.nan
        return out
