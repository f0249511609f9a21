"""Config of the ``gex_kinesthetic`` teleoperator (hand-by-hand teaching of the GX11). Cheap to import."""

from __future__ import annotations

from dataclasses import dataclass

from lerobot.teleoperators.config import TeleoperatorConfig

from lerobot_dextac.robots.gex_dextac.config_gex_dextac import DEFAULT_WORLD_ID


@TeleoperatorConfig.register_subclass("gex_kinesthetic")
@dataclass
class GexKinestheticConfig(TeleoperatorConfig):
    # Must equal the robot's --robot.world_id: the teleoperator reads (and on the sim, moves) that hand.
    world_id: str = DEFAULT_WORLD_ID
    # Simulated hand only: after a demonstration finished (outcome decided or 15 s) the scripted teacher
    # keeps holding the hand. None: until the next lerobot-record episode begins, so one recorded episode
    # is one demonstration. An integer n: for n frames, then the next demonstration (next seed) starts
    # within the same episode (for drivers that do not announce episodes).
    hold_frames: int | None = None
    # Simulated hand only. Under lerobot-record each new episode starts a new demonstration (next seed):
    # the teleoperator listens for lerobot-record's "Recording episode N" log line. For other drivers,
    # a pause of at least this many seconds between teaching steps can be taken as the episode boundary
    # instead. None = off (a stalled loop would otherwise restart a demonstration mid-episode).
    new_demo_after_pause_s: float | None = None

    def __post_init__(self) -> None:
        if not self.world_id:
            raise ValueError("world_id must be a non-empty string")
        if self.new_demo_after_pause_s is not None and self.new_demo_after_pause_s < 0:
            raise ValueError(f"new_demo_after_pause_s must be >= 0 or None, got {self.new_demo_after_pause_s}")
        if self.hold_frames is not None and self.hold_frames < 0:
            raise ValueError(f"hold_frames must be >= 0 or None, got {self.hold_frames}")
