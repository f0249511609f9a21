"""``--env.type=dextac_syringe``: the DexTac injection task as a LeRobot eval env.

Importing this module only registers the draccus EnvConfig subclass and the gymnasium id (both cheap:
no MuJoCo, Pinocchio or renderer); :mod:`lerobot_dextac.envs.dextac_syringe_env` loads when an env is
built. The gym id is registered here, at import, because async forkserver workers unpickle this config
and then call ``gym.make`` on it.

Observation = the recorded datasets' contract (:mod:`lerobot_dextac.features`): ``agent_pos`` (20,)
float32 in STATE_KEYS order → ``observation.state``; ``pixels`` = {cam: HxWx3 uint8} for cam in CAMERAS
→ ``observation.images.<cam>``. Action = the policy's 20-vector in ACTION_KEYS order; the tactile
controller runs inside ``step``.

Per-episode outcomes: ``eval_info.json`` keeps only ``is_success``, so partial vs failure would be lost.
Each finished episode therefore appends one JSON line to ``<outcome_dir>/episodes_<pid>_<n>.jsonl``
(see :func:`resolve_outcome_dir` for where that is); ``lerobot-dextac-report`` reads them.
"""

from __future__ import annotations

import logging
import os
import warnings
from dataclasses import dataclass, field, replace

import gymnasium as gym
from gymnasium.envs.registration import registry as gym_registry
from lerobot.configs import FeatureType, PolicyFeature
from lerobot.envs.configs import EnvConfig
from lerobot.utils.constants import ACTION, OBS_IMAGES, OBS_STATE

from lerobot_dextac.controller.config_tactile_controller import (  # numpy only
    FROM_POLICY,
    TactileControllerConfig,
    as_controller_config,
)
from lerobot_dextac.features import ACTION_KEYS, CAMERAS, DEFAULT_IMAGE_HW, FIXED_CAMERA, FPS, STATE_KEYS
from lerobot_dextac.servo import ServoSettings  # stdlib only
from lerobot_dextac.sim.marker_tracking import MarkerTrackingSettings  # light: numpy only
from lerobot_dextac.sim.syringe import SIZES_ML, SyringePoseOffset, SyringePoseRange  # noqa: F401 (SIZES_ML re-exported)
from lerobot_dextac.task_settings import (  # noqa: F401 (START_MODES re-exported)
    START_MODES,
    check_choice,
    check_friction,
    check_image_hw,
    check_sizes,
)

logger = logging.getLogger(__name__)

ENV_TYPE = "dextac_syringe"
GYM_PACKAGE = "gym_dextac"
GYM_TASK = "DextacSyringe-v0"
GYM_ID = f"{GYM_PACKAGE}/{GYM_TASK}"
ENTRY_POINT = "lerobot_dextac.envs.dextac_syringe_env:DextacSyringeEnv"
# Largest picture render() can make: the scene's offscreen buffer (<global offheight/offwidth> in
# sim/assets/scene_syringe.xml), (height, width) pixels.
RENDER_MAX_HW: tuple[int, int] = (480, 640)


def check_render_hw(h: int, w: int) -> None:
    if not (1 <= int(h) <= RENDER_MAX_HW[0] and 1 <= int(w) <= RENDER_MAX_HW[1]):
        raise ValueError(f"render size must be within {RENDER_MAX_HW[0]}x{RENDER_MAX_HW[1]} (the scene's "
                         f"offscreen buffer), got {h}x{w}")
OUTCOME_DIR_ENV = "DEXTAC_OUTCOME_DIR"  # env var: where episodes write their outcome records
OUTCOME_SUBDIR = "dextac_outcomes"  # default: this folder inside lerobot-eval's --output_dir

if GYM_ID not in gym_registry:
    gym.register(id=GYM_ID, entry_point=ENTRY_POINT)




def controller_from_old_flags(controller: TactileControllerConfig | str, cop_force_direction: str | None,
                              estimated_stiffness: bool | None) -> TactileControllerConfig:
    """The env's controller config, with this release's deprecated flags (``--env.controller=<mode>``,
    ``--env.cop_force_direction``, ``--env.estimated_stiffness``) moved into it, each with a warning that
    names its replacement. The config's own checks name a bad mode or direction and the allowed ones."""
    def deprecated(old: str, new: str) -> None:
        msg = f"{old} is deprecated and goes in the next release; use {new}"
        warnings.warn(msg, DeprecationWarning, stacklevel=3)
        logger.warning(msg)

    if controller is None:  # as_controller_config's "the default" is not a value the env's flag may take
        raise TypeError("env controller must be a TactileControllerConfig or a mode name, got None")
    if isinstance(controller, str):
        deprecated(f"--env.controller={controller}", f"--env.controller.mode={controller}")
    controller = as_controller_config(controller)
    if cop_force_direction is not None:
        deprecated(f"--env.cop_force_direction={cop_force_direction}",
                   f"--env.controller.cop_force_direction={cop_force_direction}")
        controller = replace(controller, cop_force_direction=cop_force_direction)
    if estimated_stiffness is not None:
        new = "--env.controller.finger_kp_scale=null" if not estimated_stiffness else "the default controller"
        deprecated(f"--env.estimated_stiffness={str(estimated_stiffness).lower()}", new)
        if not estimated_stiffness:
            controller = replace(controller, finger_kp_scale=None)
    return controller


def resolve_outcome_dir(explicit: str | None) -> str | None:
    """Where episode outcome records go: ``--env.outcome_dir``, else $DEXTAC_OUTCOME_DIR, else
    ``<lerobot-eval output_dir>/dextac_outcomes``, else nowhere (None; info still carries the outcome)."""
    if explicit:
        return str(explicit)
    if os.environ.get(OUTCOME_DIR_ENV):
        return os.environ[OUTCOME_DIR_ENV]
    from lerobot_dextac.lerobot_compat import eval_output_dir

    out = eval_output_dir()
    return str(out / OUTCOME_SUBDIR) if out is not None else None


@EnvConfig.register_subclass(ENV_TYPE)
@dataclass
class DextacSyringeEnvConfig(EnvConfig):
    """Simulated GX11 + BioTip injection task (MuJoCo) with the tactile controller inside ``step``."""

    task: str | None = GYM_TASK
    fps: int = FPS  # control rate, Hz (one env step = one 30 Hz control step)
    # Syringe size(s), mL: one int, or a list (``--env.syringe_ml=[30,50]``) giving one eval task per size.
    syringe_ml: int | list[int] = 30
    # The tactile controller inside step, embedded as the robot's --robot.controller: --env.controller.mode=
    # position (joint targets only), force (eq. 9), force_cop (eqs. 9 + 10, the paper's DexTac) or from_policy
    # (the default: the mode the --policy.path checkpoint was trained for, else force_cop), and every
    # other TactileControllerConfig field (--env.controller.cop_gain=2, --env.controller.finger_kp_scale=null
    # for the exact simulated servo gain). The old --env.controller=<mode> works for this release, with a
    # deprecation warning (the str in the type is that old form).
    controller: TactileControllerConfig | str = field(
        default_factory=lambda: TactileControllerConfig(mode=FROM_POLICY))
    # Deprecated for this release, each with its warning: --env.controller.cop_force_direction=... and
    # --env.controller.finger_kp_scale=null (for --env.estimated_stiffness=false). None: not given.
    cop_force_direction: str | None = None
    estimated_stiffness: bool | None = None
    # The simulated XL330s: torque ceiling = torque constant x goal current (--env.servo.goal_current_ma=...).
    servo: ServoSettings = field(default_factory=ServoSettings)
    # BioTip readout: marker noise, lost markers, latency (--env.tracking.enabled=false: ideal sensing).
    tracking: MarkerTrackingSettings = field(default_factory=MarkerTrackingSettings)
    # Where each seed's syringe sits: half-widths of the uniform pose randomization (lateral_mm 4, normal_mm 3,
    # axial_mm 3, roll_deg 8; the paper gives no range, see sim.syringe.SyringePoseRange), e.g.
    # --env.pose_range.lateral_mm=8. Part of the physics version.
    pose_range: SyringePoseRange = field(default_factory=SyringePoseRange)
    # A fixed shift of every seed's syringe (mm along the same directions, roll in degrees; all 0 by default):
    # the robustness suite's perturbation, e.g. --env.pose_offset.lateral_mm=6. Each outcome record states it.
    pose_offset: SyringePoseOffset = field(default_factory=SyringePoseOffset)
    # Friction of the BioTip's gel on the plunger's thumb rest (polypropylene); None: the scene's 0.7
    # (docs/physics.md). The robustness suite sweeps it; a changed value is other physics (its own version).
    press_friction: float | None = None
    # "open": open hand, syringe free in its holder (Experiment A); "grasped": start holding it (Experiment B).
    start: str = "open"
    # Image sizes, pixels: the fixed camera and each of the six tactile images.
    observation_height: int = DEFAULT_IMAGE_HW[0]
    observation_width: int = DEFAULT_IMAGE_HW[1]
    tactile_height: int = DEFAULT_IMAGE_HW[0]
    tactile_width: int = DEFAULT_IMAGE_HW[1]
    # Syringe-pose seed of the first reset when reset() is given no seed (lerobot-eval passes its own
    # seeds, --seed, default 1000, +1 per episode); later unseeded resets count up from it.
    seed: int = 0
    episode_length_s: float = 15.0  # the paper's time limit; the episode ends earlier once decided
    # Folder for per-episode outcome records (JSON lines); None = $DEXTAC_OUTCOME_DIR or
    # <lerobot-eval --output_dir>/dextac_outcomes.
    outcome_dir: str | None = None
    render_mode: str = "rgb_array"
    # Size of the pictures in lerobot-eval's videos (fixed camera + force/CoP overlay), pixels; at most
    # 480x640. Independent of the policy's input size.
    render_height: int = 480
    render_width: int = 640
    features: dict[str, PolicyFeature] = field(default_factory=dict)
    features_map: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        sizes = self.syringe_sizes
        check_sizes(sizes)
        if len(set(sizes)) != len(sizes):
            raise ValueError(f"syringe_ml lists a size twice: {sizes!r}")
        from lerobot_dextac.policies.dextac_act.configuration_dextac_act import controller_for_deployment

        self.controller = controller_for_deployment(
            controller_from_old_flags(self.controller, self.cop_force_direction, self.estimated_stiffness),
            "--env.controller.mode")
        self.cop_force_direction = self.estimated_stiffness = None  # taken into the controller's config
        check_choice("start", self.start, START_MODES)
        self.servo.validate()
        self.tracking.validate()
        self.pose_range.validate()
        self.pose_offset.validate()
        if self.press_friction is not None:
            check_friction("press_friction", self.press_friction)
        check_image_hw("observation_height/width", (self.observation_height, self.observation_width))
        check_image_hw("tactile_height/width", (self.tactile_height, self.tactile_width))
        check_render_hw(self.render_height, self.render_width)
        if not 1.0 / self.fps <= self.episode_length_s <= 600.0:
            raise ValueError(f"episode_length_s must be in [1/fps, 600] s, got {self.episode_length_s!r}")
        if self.fps != FPS:
            raise ValueError(f"fps must be {FPS} (the simulator's control rate), got {self.fps!r}")
        if self.render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array', got {self.render_mode!r}")
        # Env features keyed as the env emits them, mapped to the dataset keys (as LeRobot's aloha env).
        self.features = {
            ACTION: PolicyFeature(type=FeatureType.ACTION, shape=(len(ACTION_KEYS),)),
            "agent_pos": PolicyFeature(type=FeatureType.STATE, shape=(len(STATE_KEYS),)),
        }
        self.features_map = {ACTION: ACTION, "agent_pos": OBS_STATE}
        for cam in CAMERAS:
            self.features[f"pixels/{cam}"] = PolicyFeature(type=FeatureType.VISUAL, shape=(*self.camera_hw(cam), 3))
            self.features_map[f"pixels/{cam}"] = f"{OBS_IMAGES}.{cam}"

    @property
    def package_name(self) -> str:
        """The module whose import registers :data:`GYM_ID` (LeRobot imports it when the id is missing)."""
        return __name__

    @property
    def gym_id(self) -> str:
        """The registered gymnasium id (LeRobot's default would be ``gym_<type>/<task>``, not registered)."""
        return GYM_ID

    @property
    def syringe_sizes(self) -> list[int]:
        return [self.syringe_ml] if isinstance(self.syringe_ml, int) else list(self.syringe_ml)

    def camera_hw(self, cam: str) -> tuple[int, int]:
        if cam == FIXED_CAMERA:
            return (self.observation_height, self.observation_width)
        return (self.tactile_height, self.tactile_width)

    @property
    def max_episode_steps(self) -> int:
        return int(round(self.episode_length_s * self.fps))

    def env_kwargs(self, syringe_ml: int, outcome_dir: str | None = None) -> dict:
        """Keyword arguments of :class:`~lerobot_dextac.envs.dextac_syringe_env.DextacSyringeEnv` for one size."""
        return {
            "syringe_ml": int(syringe_ml),
            "controller": self.controller,
            "servo": self.servo,
            "tracking": self.tracking,
            "pose_range": self.pose_range,
            "pose_offset": self.pose_offset,
            "press_friction": self.press_friction,
            "start": self.start,
            "fixed_camera_hw": (self.observation_height, self.observation_width),
            "tactile_hw": (self.tactile_height, self.tactile_width),
            "seed": self.seed,
            "episode_steps": self.max_episode_steps,
            "outcome_dir": outcome_dir,
            "render_mode": self.render_mode,
            "render_hw": (self.render_height, self.render_width),
        }

    @property
    def gym_kwargs(self) -> dict:
        """Kwargs for the first size (LeRobot's generic path); :meth:`create_envs` builds every size."""
        return self.env_kwargs(self.syringe_sizes[0], self.outcome_dir)

    def task_group(self, syringe_ml: int) -> str:
        return f"{ENV_TYPE}_{syringe_ml}ml"

    def create_envs(self, n_envs: int, use_async_envs: bool = False) -> dict[str, dict[int, gym.vector.VectorEnv]]:
        """``{"dextac_syringe_<size>ml": {0: VectorEnv}}``, one task per syringe size.

        Every sub-env is wrapped in LeRobot's ``FreezeAfterEpisodeEnd`` so gymnasium's autoreset does not
        run (and record) a phantom episode while the slowest sub-env finishes. Async envs are LeRobot's
        lazy forkserver ``_LazyAsyncVectorEnv`` (workers start at the task's first reset, one task alive at
        a time); the MuJoCo renderer of each sub-env is created on its first render, inside its worker.
        """
        from lerobot.envs.utils import freeze_after_episode_end

        from lerobot_dextac.lerobot_compat import lazy_async_vector_env

        if n_envs < 1:
            raise ValueError(f"n_envs must be >= 1, got {n_envs}")
        outcome_dir = resolve_outcome_dir(self.outcome_dir)
        if outcome_dir is None:
            logger.warning(
                "dextac_syringe: no outcome_dir (set --env.outcome_dir or $%s): partial/failure "
                "outcomes will only be in info, not on disk for lerobot-dextac-report",
                OUTCOME_DIR_ENV,
            )
        else:
            logger.info("dextac_syringe: writing per-episode outcomes to %s", outcome_dir)
        out: dict[str, dict[int, gym.vector.VectorEnv]] = {}
        spaces = None
        for size in self.syringe_sizes:
            kwargs = self.env_kwargs(size, outcome_dir)

            def _make_one(kwargs=kwargs):
                return gym.make(GYM_ID, disable_env_checker=self.disable_env_checker, **kwargs)

            fns = [freeze_after_episode_end(_make_one) for _ in range(n_envs)]
            if use_async_envs and n_envs > 1:
                # _LazyAsyncVectorEnv wraps each fn in FreezeAfterEpisodeEnd itself: pass the bare factories.
                lazy = lazy_async_vector_env()([_make_one] * n_envs, *(spaces or (None, None, None)))
                spaces = spaces or (lazy.observation_space, lazy.action_space, lazy.metadata)
                out[self.task_group(size)] = {0: lazy}
            else:
                out[self.task_group(size)] = {
                    0: gym.vector.SyncVectorEnv(fns, autoreset_mode=gym.vector.AutoresetMode.NEXT_STEP)
                }
        return out
