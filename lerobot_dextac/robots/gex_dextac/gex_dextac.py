"""``gex_dextac``: the GX11 three-finger hand with BioTip fingertips as a LeRobot ``Robot``.

Observation (names from :mod:`lerobot_dextac.features`): ``joint1.pos`` … ``joint11.pos`` (rad),
``<finger>.force_n`` (N), ``<finger>.cop_x_mm`` / ``cop_y_mm`` (mm, sensor frame), the fixed camera
``fixed_rgb`` and the six tactile images ``<finger>_tactile_<left|right>``, each (H, W, 3) uint8.
Action: the DexTac a_t = joint targets (rad), F_d (N, one per finger), C_d (mm, x/y per finger), with the
same 20 names as the scalar observation.

Teaching mode: the motors are backdrivable, a ``gex_kinesthetic`` teleoperator on the same ``world_id``
moves the hand, and ``send_action`` commands nothing (it validates, clips and returns the action).
Deployment mode: ``send_action`` clips the action to the joint limits and the safety limits, hands it
to the tactile controller (eqs. 8-10, :mod:`lerobot_dextac.controller.tactile_controller`), which turns
it and the last observed force/CoP into joint targets, and returns the (clipped) action it was given;
the controller's own record of the step (x_p, x_f, x_r, force and CoP errors, joint targets) is
``robot.last_controller_step``.
"""

from __future__ import annotations

import dataclasses
import logging
import sys
from functools import cached_property

import numpy as np
from lerobot.robots.robot import Robot
from lerobot.utils.decorators import check_if_already_connected, check_if_not_connected

from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    COP_SLICE,
    FINGERS,
    FIXED_CAMERA,
    FORCE_SLICE,
    JOINT_KEYS,
    JOINT_SLICE,
    STATE_KEYS,
    STEREO_SIDES,
    tactile_camera,
)
from lerobot_dextac.robots.gex_dextac import sim_backend
from lerobot_dextac.robots.gex_dextac.config_gex_dextac import GexDextacConfig
from lerobot_dextac.robots.gex_dextac.sensor_hold import SensorHold

logger = logging.getLogger(__name__)

KINESTHETIC_TELEOP = "gex_kinesthetic"


class GexDextac(Robot):
    config_class = GexDextacConfig
    name = "gex_dextac"

    def __init__(self, config: GexDextacConfig):
        super().__init__(config)
        self.config = config
        self.backend = None
        self.world: sim_backend.SharedWorld | None = None
        # LeRobot's convention: the camera objects, built unconnected (the backend connects them). The
        # simulation renders its images and has none, so lerobot-record writes them in its loop thread.
        self.hand_cameras: dict = self._make_cameras()
        # --robot.cameras: extra views (any LeRobot camera), connected and read by the robot on both backends.
        self.extra_cameras: dict = self._make_extra_cameras()
        self.cameras: dict = {**self.hand_cameras, **self.extra_cameras}
        self._lower: np.ndarray | None = None
        self._upper: np.ndarray | None = None
        self._last_joints: np.ndarray | None = None
        self.last_state = None
        self._controller = None  # built on first deployment command (loads Pinocchio)
        self.last_controller_step = None
        self._hold: SensorHold | None = None  # built at connect (a fresh count per connection)
        self._marker_log = None  # MarkerLogWriter of this connection (log_markers)
        self._references: dict = {}  # finger -> reference cloud P_i(0), mm (the displays colour by displacement)
        self._tactile_params: dict = {}  # the backend's tactile_parameters() at connect
        if config.dataset_markers:  # lerobot-record is loaded (and its reach needed) by the time it builds a robot
            from lerobot_dextac.lerobot_compat.recording import install_record_array_features

            install_record_array_features()
        self._display_layout_sent = False

    # ------------------------------------------------------------------ features
    @cached_property
    def _camera_shapes(self) -> dict[str, tuple[int, int, int]]:
        shapes = {FIXED_CAMERA: (*self.config.fixed_camera_hw, 3)}
        for f in FINGERS:
            for s in STEREO_SIDES:
                shapes[tactile_camera(f, s)] = (*self.config.tactile_hw, 3)
        shapes = {k: shapes[k] for k in CAMERAS}
        for name, cam in self.config.cameras.items():
            shapes[name] = (int(cam.height), int(cam.width), 3)
        return shapes

    @cached_property
    def _marker_specs(self) -> dict:
        """Robot feature -> dataset feature spec of the clouds, masks and CoP flags (``dataset_markers``);
        their dataset keys are ``observation.<feature>``, as in the demos (``datasets.schema.marker_features``)."""
        if not self.config.dataset_markers:
            return {}
        from lerobot_dextac.datasets.schema import marker_features

        return {k.removeprefix("observation."): v for k, v in marker_features().items()}

    @property
    def observation_features(self) -> dict:
        """Scalars (``float``), cameras ((H, W, 3)) and, with ``dataset_markers``, the marker arrays as dataset
        feature specs (dicts): lerobot-record stores those through ``lerobot_compat.install_record_array_features``;
        LeRobot's own ``hw_to_dataset_features`` elsewhere leaves them out."""
        return {**{k: float for k in STATE_KEYS}, **self._camera_shapes, **self._marker_specs}

    @property
    def action_features(self) -> dict:
        return {k: float for k in ACTION_KEYS}

    # ------------------------------------------------------------------ connection
    @property
    def is_connected(self) -> bool:
        return self.backend is not None and self.backend.is_connected

    @property
    def is_calibrated(self) -> bool:
        # sim: nothing to calibrate; real: the backend loads (or makes) its motor calibration file
        return bool(getattr(self.backend, "is_calibrated", True)) if self.backend is not None else True

    def calibrate(self) -> None:
        if self.backend is not None and hasattr(self.backend, "calibrate"):
            self.backend.calibrate()  # writes self.calibration_fpath (validated, atomic)
            self.calibration = dict(getattr(self.backend, "calibration", {}))

    def configure(self) -> None:
        self.backend.set_teaching(self.config.mode == "teaching")

    @check_if_already_connected
    def connect(self, calibrate: bool = True) -> None:
        backend = self._make_backend()
        backend.connect()
        try:
            self.world = sim_backend.attach_backend(self.config.world_id, backend, self.config.mode)
        except Exception:
            backend.disconnect()
            raise
        self.backend = backend
        if self.config.mode == "deployment" and isinstance(backend, sim_backend.SimHandBackend):
            sim_backend.ensure_episode_listener()  # each lerobot-record / lerobot-rollout episode: the next seed
        self._hold = SensorHold(self.config.max_held_sensor_frames, sim_backend.SensorFault)
        from lerobot_dextac.tactile.biotip import dome_markers

        params = self.backend.tactile_parameters() if hasattr(self.backend, "tactile_parameters") else {}
        refs = params.get("reference_mm", {})  # the sensor's P_i(0); today's dome where it reports none
        self._references = {f: np.asarray(refs[f]) if f in refs else dome_markers() for f in FINGERS}
        self._tactile_params = params
        self._display_layout_sent = False
        if self.config.log_markers:
            self._open_marker_log(params)
        if self._marker_specs:
            from lerobot_dextac.lerobot_compat.recording import on_record_dataset

            on_record_dataset(id(self), self._on_record_dataset)
        self.world.extra["max_held_sensor_frames"] = self.config.max_held_sensor_frames  # the teleop's reads too
        try:
            self._connect_extra_cameras()
            if calibrate and not self.is_calibrated:
                self.calibrate()  # first time: the backend then opens the fingertip cameras too
            self.configure()
            self._lower, self._upper = (np.asarray(a, dtype=np.float64) for a in backend.joint_limits())
        except BaseException:
            self.disconnect()  # torque off, everything closed
            raise
        logger.info("%s connected (backend=%s, mode=%s, world_id=%s)", self, self.config.backend,
                    self.config.mode, self.config.world_id)

    def _make_cameras(self) -> dict:
        if self.config.backend != "real":
            return {}
        from lerobot_dextac.robots.gex_dextac import real_backend

        return real_backend.make_hand_cameras(self.config.real)

    def _make_extra_cameras(self) -> dict:
        if not self.config.cameras:
            return {}
        from lerobot.cameras.utils import make_cameras_from_configs

        return make_cameras_from_configs(self.config.cameras)

    def _connect_extra_cameras(self) -> None:
        for name, cam in self.extra_cameras.items():
            try:
                cam.connect()
            except Exception as err:
                raise RuntimeError(f"extra camera {name!r} ({type(cam).__name__}) did not connect: {err}") from err

    def _disconnect_extra_cameras(self) -> None:
        for name, cam in self.extra_cameras.items():
            try:
                if getattr(cam, "is_connected", False):
                    cam.disconnect()
            except Exception as err:  # the others still get closed
                logger.error("could not disconnect extra camera %r: %s", name, err)

    def _make_backend(self):
        cfg = self.config
        if cfg.backend == "sim":
            return sim_backend.SimHandBackend(
                syringe_ml=cfg.syringe_ml, seed=cfg.seed, start=cfg.start, fixed_camera_hw=cfg.fixed_camera_hw,
                tactile_hw=cfg.tactile_hw, teaching=cfg.mode == "teaching", servo=cfg.servo,
            )
        # backend == "real": the hardware backend is a separate module (separate issue); import it only here.
        try:
            from lerobot_dextac.robots.gex_dextac import real_backend
        except ModuleNotFoundError as err:
            if err.name and err.name.endswith("real_backend"):
                raise RuntimeError(
                    "gex_dextac backend='real' needs lerobot_dextac/robots/gex_dextac/real_backend.py "
                    "(RealHandBackend, RealBackendConfig), which is not available in this install; "
                    "use --robot.backend=sim"
                ) from err
            raise
        if not hasattr(real_backend, "RealHandBackend") or not hasattr(real_backend, "RealBackendConfig"):
            raise RuntimeError("real_backend.py must define RealHandBackend and RealBackendConfig")
        wiring = {f.name: getattr(cfg.real, f.name) for f in dataclasses.fields(cfg.real)}
        # The settings both backends share; the motor calibration file is LeRobot's Robot.calibration_fpath.
        shared = {"fixed_camera_hw": cfg.fixed_camera_hw, "tactile_hw": cfg.tactile_hw, "fps": cfg.fps,
                  "teaching": cfg.mode == "teaching", "motor_settings": cfg.servo,
                  "calibration_fpath": str(self.calibration_fpath)}
        return real_backend.RealHandBackend(real_backend.RealBackendConfig(**wiring, **shared),
                                            cameras=self.hand_cameras)

    def _open_marker_log(self, params: dict) -> None:
        from lerobot_dextac import marker_log

        cfg = self.config
        header = {"robot": self.name, "robot_id": self.id, "backend": cfg.backend, "mode": cfg.mode,
                  "syringe_ml": cfg.syringe_ml, "seed": cfg.seed, "tactile": params}
        log_dir = cfg.marker_log_dir or marker_log.default_log_dir(str(self.id))
        self._marker_log = marker_log.MarkerLogWriter(log_dir, header)
        logs = f" --logs='[{cfg.marker_log_dir}]'" if cfg.marker_log_dir else ""
        logger.info("%s: marker clouds logged to %s (add them to a recorded dataset with "
                    "`lerobot-dextac-add-markers --root=ROOT%s`)", self, self._marker_log.rows_path, logs)

    def _on_record_dataset(self, dataset) -> None:
        """lerobot-record's dataset, before its first episode: write the session's tactile parameters (the
        reference clouds P_i(0) the stored clouds are displacements from) to ``meta/dextac_biotip.json``, or, on
        ``--resume=true``, check that the dataset's are this hand's (ValueError naming the difference)."""
        from pathlib import Path

        from lerobot_dextac.datasets.schema import read_biotip_meta, write_biotip_meta
        from lerobot_dextac.tactile import biotip

        if not all(f"observation.{k}" in dataset.meta.features for k in self._marker_specs):
            return
        root = Path(dataset.root)
        p = self._tactile_params
        ours = {"reference_mm": self._references,
                "force_gain_n_per_mm": p.get("force_gain_n_per_mm", biotip.FORCE_GAIN_N_PER_MM),
                "press_threshold_mm": p.get("press_threshold_mm", biotip.PRESS_THRESHOLD_MM),
                "min_contact_markers": p.get("min_contact_markers"), "cop_min_force_n": p.get("cop_min_force_n")}
        theirs = read_biotip_meta(root)
        if theirs is None:
            write_biotip_meta(root, **ours)
            return
        diffs = []
        for f in FINGERS:
            a, b = theirs["reference_markers_mm"].get(f), np.asarray(ours["reference_mm"][f], np.float64)
            if a is not None and (a.shape != b.shape or not np.allclose(a, b, atol=2e-6, rtol=0, equal_nan=True)):
                gap = np.nanmax(np.abs(a - b)) if a.shape == b.shape else float("nan")
                diffs.append(f"{f} reference cloud {a.shape} differs (up to {gap:.6f} mm)")
        for k in ("force_gain_n_per_mm", "press_threshold_mm"):
            a, b = theirs.get(k), ours[k]
            same = (a == b) if isinstance(a, dict) or isinstance(b, dict) else np.isclose(float(a), float(b))
            if not same:
                diffs.append(f"{k} {a!r} in the dataset, {b!r} on this hand")
        if diffs:
            raise ValueError(f"{root / 'meta' / 'dextac_biotip.json'}: the dataset's marker clouds were recorded with "
                             f"other tactile parameters than this hand's: {'; '.join(diffs)}. Its clouds would not "
                             "decode against one reference; record into a new --dataset.root (nothing was written)")

    def disconnect(self) -> None:
        from lerobot_dextac.lerobot_compat.recording import on_record_dataset

        on_record_dataset(id(self), None)
        if self._marker_log is not None:
            self._marker_log.close()
            self._marker_log = None
        self._disconnect_extra_cameras()
        if self.backend is None:
            return
        try:
            self.backend.disconnect()  # the backend's contract: torque off on hardware
        finally:
            sim_backend.detach_backend(self.config.world_id)
            sim_backend.remove_episode_listener()
            self.backend = None
            self.world = None

    # ------------------------------------------------------------------ observation
    def _check_ready(self) -> None:
        """Beyond LeRobot's connection check (the decorators): teaching needs the kinesthetic teleop."""
        if self.config.mode == "teaching" and self.world.teleop_type != KINESTHETIC_TELEOP:
            got = self.world.teleop_type
            raise RuntimeError(
                f"gex_dextac in teaching mode needs the '{KINESTHETIC_TELEOP}' teleoperator on world_id="
                f"{self.config.world_id!r} (the motors are backdrivable, only hand-by-hand teaching moves the "
                f"hand), got {'no gex teleoperator' if got is None else repr(got)}; use --teleop.type="
                f"{KINESTHETIC_TELEOP} with the same world_id, or --robot.mode=deployment"
            )

    def _make_safe(self) -> None:
        """Torque off (teaching = backdrivable) before an error leaves the loop."""
        try:
            self.backend.set_teaching(True)
        except Exception as err:  # the error being raised matters more
            logger.error("could not switch %s to torque off: %s", self, err)

    @check_if_not_connected
    def get_observation(self) -> dict:
        self._check_ready()
        if self.config.mode == "teaching" and hasattr(self.backend, "start_frame"):
            # sim: a new lerobot-record episode begins the next demonstration
            self.backend.start_frame(self.world.extra.pop("episode_announced", None))
        elif hasattr(self.backend, "start_episode") and "episode_announced" in self.world.extra:
            # sim deployment: a new lerobot-record / lerobot-rollout episode starts on the next seed
            self.backend.start_episode(self.world.extra.pop("episode_announced"))
        state = self.backend.read_state()
        obs: dict = {}
        q = np.asarray(state.joints_rad, dtype=np.float64)
        if q.shape != (len(JOINT_KEYS),) or not np.all(np.isfinite(q)):
            self._make_safe()
            raise sim_backend.SensorFault(f"joint encoders returned {q!r}; expected {len(JOINT_KEYS)} finite angles")
        try:  # a short dropout repeats the last good frame; a longer one is a fault
            state = self._hold.apply(state, self._camera_shapes[tactile_camera(FINGERS[0], STEREO_SIDES[0])],
                                     self._camera_shapes[FIXED_CAMERA], check_fixed=True)
        except sim_backend.SensorFault:
            self._make_safe()
            raise
        self.last_state = state  # the full HandState (marker clouds too) behind this observation
        self._last_joints = q
        obs.update({k: float(v) for k, v in zip(JOINT_KEYS, q, strict=True)})
        for f in FINGERS:
            tip = state.fingertips[f]
            obs[f"{f}.force_n"] = float(tip.force_n)
            obs[f"{f}.cop_x_mm"] = float(tip.cop_mm[0])
            obs[f"{f}.cop_y_mm"] = float(tip.cop_mm[1])
            for s in STEREO_SIDES:
                obs[tactile_camera(f, s)] = np.ascontiguousarray(tip.images[s], dtype=np.uint8)
        obs[FIXED_CAMERA] = np.ascontiguousarray(state.fixed_rgb, dtype=np.uint8)
        for name, cam in self.extra_cameras.items():
            try:
                obs[name] = cam.async_read()
            except Exception as err:
                self._make_safe()
                raise sim_backend.SensorFault(f"extra camera {name!r} delivered no frame: {err}") from err
        if self._marker_log is not None:
            self._marker_log.append(np.array([obs[k] for k in STATE_KEYS], dtype=np.float32),
                                    {f: state.fingertips[f].markers_mm for f in FINGERS})
        if self._marker_specs:  # the dataset's layout (datasets.schema): int16 10 um steps from P_i(0), masks, flags
            from lerobot_dextac.datasets.schema import cop_valid_flags, encode_marker_cloud
            from lerobot_dextac.features import COP_VALID_KEY, marker_cloud_key, marker_valid_key

            for f in FINGERS:
                steps, valid = encode_marker_cloud(state.fingertips[f].markers_mm, self._references[f])
                obs[marker_cloud_key(f).removeprefix("observation.")] = steps
                obs[marker_valid_key(f).removeprefix("observation.")] = valid
            obs[COP_VALID_KEY.removeprefix("observation.")] = cop_valid_flags([obs[k] for k in STATE_KEYS])
        if self.config.display_markers and "rerun" in sys.modules:  # rerun is imported by --display_data
            self._display_tactile(state)
        return {k: obs[k] for k in self.observation_features}

    def _display_tactile(self, state) -> None:
        """``--display_data=true``: the fingertips in the rerun recording LeRobot opened (none: nothing)."""
        import rerun as rr

        if rr.get_data_recording() is None:
            return
        from lerobot_dextac.tactile.rerun_log import log_fingertip

        for f in FINGERS:
            tip = state.fingertips[f]
            log_fingertip("tactile", f, tip.markers_mm, self._references[f], tip.force_n, tip.cop_mm)
        if not self._display_layout_sent:
            import rerun.blueprint as rrb

            from lerobot_dextac.lerobot_compat import add_views_to_live_display

            self._display_layout_sent = add_views_to_live_display(
                [rrb.Spatial3DView(origin=f"tactile/{f}", name=f"{f} markers") for f in FINGERS])

    # ------------------------------------------------------------------ action
    def action_vector(self, action: dict) -> np.ndarray:
        """Validate an action dict and return it as the 20-vector in ACTION_KEYS order."""
        missing = [k for k in ACTION_KEYS if k not in action]
        if missing:
            raise ValueError(f"gex_dextac action is missing {missing}; expected keys {list(ACTION_KEYS)}")
        vec = np.array([float(action[k]) for k in ACTION_KEYS], dtype=np.float64)
        bad = [k for k, v in zip(ACTION_KEYS, vec, strict=True) if not np.isfinite(v)]
        if bad:
            raise ValueError(f"gex_dextac action has non-finite values for {bad}")
        return vec

    def clip_action(self, vec: np.ndarray, measured_joints: np.ndarray | None) -> np.ndarray:
        """Joint limits, max joint step per frame from the measured joints, F_d in [0, max_force_n],
        C_d within max_cop_mm of the dome axis."""
        cfg = self.config
        out = vec.copy()
        q = np.clip(out[JOINT_SLICE], self._lower, self._upper)
        if measured_joints is not None:
            # LeRobot's own step cap (what max_relative_target does for its arms), per joint.
            from lerobot.robots.utils import ensure_safe_goal_position

            safe = ensure_safe_goal_position(
                {k: (float(q[i]), float(measured_joints[i])) for i, k in enumerate(JOINT_KEYS)},
                float(cfg.max_joint_step_rad))
            q = np.clip(np.array([safe[k] for k in JOINT_KEYS]), self._lower, self._upper)
        out[JOINT_SLICE] = q
        out[FORCE_SLICE] = np.clip(out[FORCE_SLICE], 0.0, cfg.max_force_n)
        cop = out[COP_SLICE].reshape(len(FINGERS), 2)
        radius = np.linalg.norm(cop, axis=1, keepdims=True)
        scale = np.where(radius > cfg.max_cop_mm, cfg.max_cop_mm / np.maximum(radius, 1e-12), 1.0)
        out[COP_SLICE] = (cop * scale).ravel()
        return out

    @check_if_not_connected
    def send_action(self, action: dict) -> dict:
        self._check_ready()
        vec = self.action_vector(action)
        if self.config.mode == "teaching":
            # Backdrivable motors: nothing is commanded; the taught action is only validated and clipped.
            sent = self.clip_action(vec, None)
        else:
            measured = self._last_joints
            if measured is None:  # send_action without a get_observation first: measure now
                measured = np.asarray(self.backend.read_joints(), dtype=np.float64)
            sent = self.clip_action(vec, measured)
            self._command(sent)
            self._last_joints = None  # the hand moved: the next clip needs a fresh measurement
        return {k: float(v) for k, v in zip(ACTION_KEYS, sent, strict=True)}

    def _command(self, sent: np.ndarray) -> None:
        """The tactile controller turns (q_d, F_d, C_d) and the measured force/CoP into joint targets."""
        if self._controller is None:
            from lerobot_dextac.controller.tactile_controller import TactileController

            self._controller = TactileController(self.config.controller, servo=self.config.servo)
        state = self.last_state
        if state is None:  # no observation yet: the controller falls back to position control
            force = cop = None
            q_t = np.asarray(self.backend.read_joints(), dtype=np.float64)
        else:
            force = np.array([state.fingertips[f].force_n for f in FINGERS])
            cop = np.stack([state.fingertips[f].cop_mm for f in FINGERS])
            q_t = np.asarray(state.joints_rad, dtype=np.float64)
        step = self._controller.step(q_t, sent, force, cop)
        self.last_controller_step = step
        self.backend.command_joints(step.q_target)
        self.last_state = None  # the hand moved: the next command needs a fresh reading
