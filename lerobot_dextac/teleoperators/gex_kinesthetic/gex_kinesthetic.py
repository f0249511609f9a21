"""``gex_kinesthetic``: the teleoperator of hand-by-hand teaching.

There is no leader device: the person moves the follower hand itself (motors backdrivable), so the
"teleoperator" reads that same hand and returns the action being taught, a_t = {joint positions (rad)
as the person moves them, fingertip force f_z (N) and CoP (mm) as measured}, under the names of
:data:`lerobot_dextac.features.ACTION_KEYS`.

It finds the hand through the shared-world registry by ``world_id`` (LeRobot builds robot and
teleoperator separately). On the simulated hand, each :meth:`get_action` is also the person's hand
moving: it advances the world one 30 Hz step under the scripted teacher's forces. On the real hand it
only reads the backdriven motors and the BioTips.
"""

from __future__ import annotations

import numpy as np
from lerobot.teleoperators.teleoperator import Teleoperator
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_dextac.features import ACTION_KEYS, FINGERS, JOINT_KEYS
from lerobot_dextac.robots.gex_dextac import sim_backend
from lerobot_dextac.robots.gex_dextac.sensor_hold import SensorHold
from lerobot_dextac.teleoperators.gex_kinesthetic.config_gex_kinesthetic import GexKinestheticConfig


class GexKinesthetic(Teleoperator):
    config_class = GexKinestheticConfig
    name = "gex_kinesthetic"

    def __init__(self, config: GexKinestheticConfig):
        super().__init__(config)
        self.config = config
        self._connected = False
        self._hold: SensorHold | None = None

    @property
    def action_features(self) -> dict:
        return {k: float for k in ACTION_KEYS}

    @property
    def feedback_features(self) -> dict:
        return {}

    @property
    def is_connected(self) -> bool:
        return self._connected

    @property
    def is_calibrated(self) -> bool:
        return True

    def calibrate(self) -> None:
        pass

    def configure(self) -> None:
        pass

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        # Registering is all: lerobot-record connects the teleoperator before the robot, so the hand
        # itself may not exist yet; it is looked up at every get_action.
        sim_backend.attach_teleop(self.config.world_id, self.name)
        sim_backend.ensure_episode_listener()
        self._connected = True
        self._hold = None  # built on the first read, with the connected robot's limit

    def disconnect(self) -> None:
        if self._connected:
            sim_backend.detach_teleop(self.config.world_id)
            sim_backend.remove_episode_listener()
        self._connected = False

    def send_feedback(self, feedback: dict) -> None:
        pass  # the person feels the hand directly

    def _backend(self):
        world = sim_backend.get_world(self.config.world_id)
        if world.backend is None:
            raise RuntimeError(
                f"gex_kinesthetic: no gex_dextac robot is connected on world_id={self.config.world_id!r}; "
                "connect the robot with the same --robot.world_id"
            )
        if world.robot_mode != "teaching":
            raise RuntimeError(
                f"gex_kinesthetic needs the gex_dextac robot in teaching mode (motors backdrivable), but "
                f"world_id={self.config.world_id!r} is in {world.robot_mode!r} mode; use --robot.mode=teaching"
            )
        return world.backend

    @check_if_not_connected
    def get_action(self) -> dict:
        backend = self._backend()
        if isinstance(backend, sim_backend.SimHandBackend):
            # The robot's get_observation (first in each loop) acts on the pause; see SimHandBackend.start_frame.
            backend.new_demo_after_pause_s = self.config.new_demo_after_pause_s
            sim_backend.ensure_episode_listener()
            backend.teach_step(hold_frames=self.config.hold_frames)  # the person moves the hand one step
            state = backend.read_state(images=False)
        else:
            state = backend.read_state()
        q = np.asarray(state.joints_rad, dtype=np.float64)
        if q.shape != (len(JOINT_KEYS),) or not np.all(np.isfinite(q)):
            raise sim_backend.SensorFault(f"joint encoders returned {q!r}; expected {len(JOINT_KEYS)} finite angles")
        if self._hold is None:  # the robot's limit: the taught force rides out the same dropouts
            limit = sim_backend.get_world(self.config.world_id).extra.get("max_held_sensor_frames", 0)
            self._hold = SensorHold(limit, sim_backend.SensorFault)
        state = self._hold.apply(state)  # a longer dropout: SensorFault naming the fingertip
        action = {k: float(v) for k, v in zip(JOINT_KEYS, q, strict=True)}
        for f in FINGERS:
            tip = state.fingertips[f]
            action[f"{f}.force_n"] = float(tip.force_n)
            action[f"{f}.cop_x_mm"] = float(tip.cop_mm[0])
            action[f"{f}.cop_y_mm"] = float(tip.cop_mm[1])
        return {k: action[k] for k in ACTION_KEYS}
