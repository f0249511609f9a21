"""The simulated GX11 hand behind the ``HandBackend`` interface, and the registry of shared worlds.

LeRobot builds the robot and the teleoperator separately and gives them nothing in common, yet in
hand-by-hand teaching both must see the same hand: the teleoperator moves it (the person), the robot
observes it. Both therefore look up a :class:`SharedWorld` by its ``world_id`` string in a process-wide
registry. The robot attaches the hand backend (it owns the world's settings: syringe, seed, image
sizes); the teleoperator attaches its type name, so the robot can refuse a teaching session driven by
anything other than ``gex_kinesthetic``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field

import numpy as np

from lerobot_dextac.features import FINGERS
from lerobot_dextac.hand_state import FingertipFrame, HandState
from lerobot_dextac.servo import ServoSettings

logger = logging.getLogger(__name__)


# ----------------------------------------------------------------------------- shared-world registry
@dataclass
class SharedWorld:
    world_id: str
    backend: object | None = None  # the HandBackend the robot attached (sim or real)
    robot_mode: str | None = None  # "teaching" / "deployment" of the attached robot
    teleop_type: str | None = None  # type name of the attached teleoperator, e.g. "gex_kinesthetic"
    extra: dict = field(default_factory=dict)

    @property
    def empty(self) -> bool:
        return self.backend is None and self.teleop_type is None

    @property
    def hears_episodes(self) -> bool:
        """Whether lerobot-record's episode announcements reach this world: a teaching session (a teleoperator)
        or a simulated hand (each deployment episode on its own seed)."""
        return self.teleop_type is not None or isinstance(self.backend, SimHandBackend)


_WORLDS: dict[str, SharedWorld] = {}


def get_world(world_id: str) -> SharedWorld:
    """The world named ``world_id`` (created empty on first use)."""
    if not isinstance(world_id, str) or not world_id:
        raise ValueError(f"world_id must be a non-empty string, got {world_id!r}")
    return _WORLDS.setdefault(world_id, SharedWorld(world_id))


def attach_backend(world_id: str, backend, mode: str) -> SharedWorld:
    world = get_world(world_id)
    if world.backend is not None and world.backend is not backend:
        raise RuntimeError(
            f"world_id={world_id!r} already has a connected gex_dextac hand; give the second robot another "
            "--robot.world_id (and its teleoperator the same one)"
        )
    world.backend, world.robot_mode = backend, mode
    return world


def detach_backend(world_id: str) -> None:
    world = _WORLDS.get(world_id)
    if world is None:
        return
    world.backend, world.robot_mode = None, None
    if world.empty:
        _WORLDS.pop(world_id, None)


def attach_teleop(world_id: str, teleop_type: str) -> SharedWorld:
    world = get_world(world_id)
    if world.teleop_type is not None and world.teleop_type != teleop_type:
        raise RuntimeError(f"world_id={world_id!r} already has a {world.teleop_type!r} teleoperator attached")
    world.teleop_type = teleop_type
    return world


def detach_teleop(world_id: str) -> None:
    world = _WORLDS.get(world_id)
    if world is None:
        return
    world.teleop_type = None
    if world.empty:
        _WORLDS.pop(world_id, None)


_ANNOUNCEMENTS_SEEN = {"any": False}  # has the listener ever fired in this process
# Held this long after a finished demonstration with no lerobot-record announcement ever seen, a
# teaching session warns: the listener is probably not firing (see lerobot_compat).
SILENT_LISTENER_WARN_S = 20.0


def _episode_announced(index: int) -> None:
    _ANNOUNCEMENTS_SEEN["any"] = True
    for world in _WORLDS.values():
        if world.hears_episodes:
            world.extra["episode_announced"] = index


def ensure_episode_listener() -> None:
    """A simulated teaching session starts the next demonstration, and a simulated deployment the next seed, when
    lerobot-record (or lerobot-rollout's episodic strategy) starts an episode (its "Recording episode N" line;
    see lerobot_compat)."""
    from lerobot_dextac.lerobot_compat import listen_for_episode_announcements

    listen_for_episode_announcements(_episode_announced)


def remove_episode_listener() -> None:
    if not any(w.hears_episodes for w in _WORLDS.values()):
        from lerobot_dextac.lerobot_compat import stop_listening_for_episode_announcements

        stop_listening_for_episode_announcements()


def registered_worlds() -> dict[str, SharedWorld]:
    """A copy of the registry (for tests and error messages)."""
    return dict(_WORLDS)


# ----------------------------------------------------------------------------- simulated hand
class SensorFault(RuntimeError):
    """A fingertip sensor stopped delivering (disconnected camera, lost markers)."""


class SimHandBackend:
    """``HandBackend`` over :class:`lerobot_dextac.sim.world.DextacSim`.

    Time advances only when the hand is driven: :meth:`command_joints` (deployment: one 30 Hz control
    step towards the target) or :meth:`teach_step` (teaching: one step under the scripted teacher's
    forces). The k-th demonstration of a teaching session runs with seed ``seed + k``.
    """

    def __init__(self, syringe_ml: int = 30, seed: int = 0, start: str = "open",
                 fixed_camera_hw: tuple[int, int] = (96, 128), tactile_hw: tuple[int, int] = (96, 128),
                 teaching: bool = True, servo: ServoSettings | None = None):
        self.syringe_ml, self.base_seed, self.start = int(syringe_ml), int(seed), start
        self.servo = servo if servo is not None else ServoSettings()  # what the simulated XL330s can give
        self.fixed_camera_hw, self.tactile_hw = tuple(fixed_camera_hw), tuple(tactile_hw)
        self._teaching = teaching
        self.sim = None
        self.teacher = None
        self.demo_index = 0  # demonstrations started on this world
        self.hold_count = 0  # frames held after the current demonstration finished
        self.finished_outcomes: list[dict] = []  # outcome of each finished demonstration, in order
        self._faults: dict[str, str] = {}  # finger -> reason (fault drill, see inject_sensor_fault)
        self.new_demo_after_pause_s: float | None = None  # set by the gex_kinesthetic teleoperator
        self._first_episode: int | None = None  # deployment: the first episode index announced (start_episode)
        self._last_teach_s: float | None = None

    # ------------------------------------------------------------------ HandBackend
    @property
    def is_connected(self) -> bool:
        return self.sim is not None

    def connect(self) -> None:
        if self.sim is not None:
            return
        from lerobot_dextac.sim.world import DextacSim, SimConfig  # MuJoCo loads here, not at import

        self.sim = DextacSim(SimConfig(
            syringe_ml=self.syringe_ml, seed=self.base_seed, start=self.start,
            mode="teaching" if self._teaching else "deployment",
            fixed_camera_hw=self.fixed_camera_hw, tactile_hw=self.tactile_hw, servo=self.servo,
        ))
        self._new_teacher()

    def disconnect(self) -> None:
        # Simulated motors: "safe" = servos off, as on the real hand.
        if self.sim is not None:
            self.sim.set_teaching(True)
            self.sim.close()
        self.sim = None
        self.teacher = None

    def set_teaching(self, teaching: bool) -> None:
        self._teaching = bool(teaching)
        if self.sim is not None:
            self.sim.set_teaching(self._teaching)

    @property
    def teaching(self) -> bool:
        return self._teaching

    def joint_limits(self) -> tuple[np.ndarray, np.ndarray]:
        self._require()
        return self.sim.lower.copy(), self.sim.upper.copy()

    def read_joints(self) -> np.ndarray:
        """(11,) rad, GX11 joint order (cheap: no tactile readout, no rendering)."""
        self._require()
        return self.sim.joint_positions()

    def read_state(self, images: bool = True) -> HandState:
        """Joints (rad), per-fingertip markers/force/CoP, and with ``images`` the fixed RGB and the six
        tactile images (H, W, 3) uint8."""
        self._require()
        state = self.sim.read_state(images=images)
        for finger, reason in self._faults.items():
            tip = state.fingertips[finger]
            state.fingertips[finger] = FingertipFrame(
                markers_mm=np.full_like(tip.markers_mm, np.nan), force_n=float("nan"),
                cop_mm=np.full(2, np.nan), images={}, healthy=False,
            )
            logger.debug("sensor fault on %s: %s", finger, reason)
        return state

    def command_joints(self, q_target_rad: np.ndarray) -> None:
        """Deployment: set the servo targets and advance one control step (1/30 s)."""
        self._require()
        if self._teaching:
            raise RuntimeError("command_joints in teaching mode: the motors are backdrivable (torque off)")
        self.sim.step(q_target=np.asarray(q_target_rad, dtype=np.float64))

    def tactile_parameters(self) -> dict:
        """What this hand's force/CoP readout uses: reference clouds P_i(0) (mm) per finger, the force gain
        (N/mm) and the press threshold (mm) of eqs. (1)-(4)."""
        from lerobot_dextac.tactile import biotip

        self._require()
        return {"reference_mm": {f: self.sim.gels[f].reference_mm.copy() for f in FINGERS},
                "force_gain_n_per_mm": biotip.FORCE_GAIN_N_PER_MM, "press_threshold_mm": biotip.PRESS_THRESHOLD_MM,
                "min_contact_markers": biotip.MIN_CONTACT_MARKERS, "cop_min_force_n": biotip.COP_MIN_FORCE_N}

    # ------------------------------------------------------------------ teaching (the scripted person)
    def demo_finished(self) -> bool:
        from lerobot_dextac.sim.world import CONTROL_HZ

        sim = self.sim
        return bool(sim.monitor.done or sim.n_steps >= int(sim.config.max_episode_s * CONTROL_HZ))

    def teach_step(self, hold_frames: int | None = None) -> None:
        """One control step of hand-by-hand teaching on the simulated hand.

        While a demonstration runs, the scripted teacher guides the fingertips. Once it is finished
        (outcome decided or 15 s), the teacher keeps holding the hand: with ``hold_frames=None`` until
        :meth:`start_frame` or :meth:`next_demo` begins the next demonstration, with an integer for that
        many frames, after which the world is reset to the next seed here (see docs/recording.md).
        """
        self._require()
        if not self._teaching:
            raise RuntimeError("teach_step needs teaching mode (the hand is in deployment)")
        if self.demo_finished():
            if hold_frames is not None and self.hold_count >= hold_frames:
                self.next_demo()
            else:
                self.hold_count += 1
                self._warn_if_listener_silent(hold_frames)
        self.sim.step(applied=self.teacher.apply)
        self._last_teach_s = time.perf_counter()

    def start_frame(self, episode_announced: int | None = None) -> None:
        """Called by the robot at the start of each teaching frame (its get_observation comes first in
        lerobot-record's loop), so a new demonstration starts with the episode's very first observation.

        A new demonstration (next seed) starts when lerobot-record announced a new episode since the last
        frame (``episode_announced``), or, if ``new_demo_after_pause_s`` is set, after such a pause since
        the last teaching step (for drivers that do not announce episodes). Nothing happens while the
        current demonstration has not taken a step yet."""
        if self.sim.n_steps == 0:
            return
        limit, last = self.new_demo_after_pause_s, self._last_teach_s
        if episode_announced is not None:
            why = f"lerobot-record episode {episode_announced}"
        elif limit and last is not None and time.perf_counter() - last >= limit:
            why = f"pause of {time.perf_counter() - last:.1f} s"
        else:
            return
        logger.info("%s: starting demonstration %d (seed %d)", why, self.demo_index + 1, self.seed + 1)
        self.next_demo()

    def start_episode(self, index: int) -> None:
        """Deployment: lerobot-record / lerobot-rollout starts its episode ``index``. The world resets to seed
        ``seed + (index - the first index announced)`` (a re-recorded episode gets its seed again, and a resumed
        dataset's first episode the base seed); a world that has not stepped since it was set up stays."""
        self._require()
        if self._first_episode is None:
            self._first_episode = index
        k = index - self._first_episode
        if k == self.demo_index and self.sim.n_steps == 0:
            return
        if self.sim.n_steps > 0:
            self.finished_outcomes.append(self.sim.monitor.result().to_dict())
        self.demo_index = k
        self.sim.reset(self.seed)
        self.sim.set_teaching(self._teaching)
        logger.info("episode %d: the simulated hand starts seed %d", index, self.seed)

    def next_demo(self) -> None:
        """Record the finished demonstration's outcome and reset to seed ``seed + demo_index``."""
        self._require()
        self.finished_outcomes.append(self.sim.monitor.result().to_dict())
        self.demo_index += 1
        self.sim.reset(self.base_seed + self.demo_index)
        self.sim.set_teaching(self._teaching)
        self._new_teacher()
        self._last_teach_s = None

    @property
    def seed(self) -> int:
        return self.base_seed + self.demo_index

    def _warn_if_listener_silent(self, hold_frames: int | None) -> None:
        """The episode boundary comes from lerobot-record's log line, which a LeRobot release may reword.
        Holding a finished demonstration for SILENT_LISTENER_WARN_S with no line ever seen (and no other
        boundary configured) is what that looks like: say so, once, instead of recording one long episode."""
        from lerobot_dextac.sim.world import CONTROL_HZ

        if (hold_frames is None and not self.new_demo_after_pause_s and not _ANNOUNCEMENTS_SEEN["any"]
                and self.hold_count == int(SILENT_LISTENER_WARN_S * CONTROL_HZ)):
            logger.warning(
                'gex_kinesthetic: demonstration %d ended %.0f s ago and no "Recording episode N" log line of '
                "lerobot-record has been seen in this process, so no new demonstration starts; the hand holds "
                "still. If lerobot-record is running, its announcement changed "
                "(lerobot_dextac/lerobot_compat/recording.py): "
                "set --teleop.hold_frames=N or --teleop.new_demo_after_pause_s=S to mark episode boundaries.",
                self.demo_index,
                SILENT_LISTENER_WARN_S,
            )

    def _new_teacher(self) -> None:
        from lerobot_dextac.sim import teacher as teacher_mod

        self.teacher = teacher_mod.ScriptedTeacher(self.sim)
        self.hold_count = 0
        if self.start == "grasped":
            # The world already closed the grasp (settle_grasp) and restarted its clock: start the teacher
            # in its push phase instead of approaching again.
            self.teacher.t0 = self.sim.t_s - self.teacher.grasp_s

    # ------------------------------------------------------------------ fault drill
    def inject_sensor_fault(self, finger: str, reason: str = "camera disconnected") -> None:
        """Make ``finger``'s BioTip stop delivering from the next read on (tests, fault drills)."""
        if finger not in FINGERS:
            raise ValueError(f"unknown finger {finger!r}; allowed: {list(FINGERS)}")
        self._faults[finger] = reason

    def clear_sensor_faults(self) -> None:
        self._faults.clear()

    def _require(self) -> None:
        if self.sim is None:
            raise RuntimeError("the simulated GX11 hand is not connected (call connect() first)")
