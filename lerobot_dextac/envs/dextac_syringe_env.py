"""Gymnasium env of the DexTac injection task: the simulated GX11 with BioTip fingertips and a syringe,
driven by a policy's DexTac action through the tactile controller.

- observation: ``{"pixels": {cam: HxWx3 uint8 for cam in CAMERAS}, "agent_pos": (20,) float32}``, the
  dataset contract of :mod:`lerobot_dextac.features` (agent_pos in STATE_KEYS order: joints rad, forces N,
  CoPs mm);
- action: (20,) in ACTION_KEYS order (absolute joint targets rad, F_d N, C_d mm); ``step`` runs the
  :class:`TactileController` in the configured mode and one 30 Hz sim step;
- an episode ends when its outcome is decided (``sim.monitor.done``: terminated) or at its time limit,
  ``episode_steps`` (15 s by default: truncated), and writes its outcome record either way;
  ``info["is_success"]`` is True only on the final step of a successful episode; ``info`` also has
  outcome/reason/plunger_fraction and the controller's force/CoP errors.

MuJoCo (and its EGL renderer) is created on the first ``reset``, inside the process that steps the env,
so forkserver vector workers never share GL contexts.
"""

from __future__ import annotations

import json
import logging
import os
from collections import OrderedDict
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from lerobot_dextac.controller.config_tactile_controller import as_controller_config, resolved
from lerobot_dextac.envs.configs import ENV_TYPE, check_render_hw
from lerobot_dextac.features import (
    ACTION_KEYS,
    CAMERAS,
    COP_SLICE,
    FINGERS,
    FIXED_CAMERA,
    FORCE_SLICE,
    FPS,
    STATE_KEYS,
    TACTILE_CAMERAS,
)

logger = logging.getLogger(__name__)

ACTION_DIM = len(ACTION_KEYS)
STATE_DIM = len(STATE_KEYS)
OUTCOME_REWARD = {"success": 1.0, "partial": 0.5, "failure": 0.0}


class DextacSyringeEnv(gym.Env):
    metadata = {"render_modes": ["rgb_array"], "render_fps": FPS}

    def __init__(
        self,
        syringe_ml: int = 30,
        controller=None,  # TactileControllerConfig, or a mode name, or None: force_cop with its defaults
        servo=None,
        tracking=None,
        pose_range=None,
        pose_offset=None,
        press_friction: float | None = None,
        start: str = "open",
        fixed_camera_hw: tuple[int, int] = (96, 128),
        tactile_hw: tuple[int, int] = (96, 128),
        seed: int = 0,
        # Not ``max_episode_steps``: gym.make takes that keyword for its own TimeLimit wrapper, which
        # would end episodes (truncated) without this env ever seeing its end or writing the record.
        episode_steps: int = 450,
        outcome_dir: str | None = None,
        render_mode: str = "rgb_array",
        render_hw: tuple[int, int] = (480, 640),
    ):
        from lerobot_dextac.sim.syringe import syringe_spec
        from lerobot_dextac.task_settings import START_MODES, check_choice

        super().__init__()
        syringe_spec(syringe_ml)  # raises on an unknown size, naming the allowed ones
        controller = resolved(as_controller_config(controller))  # from_policy here: force_cop
        check_choice("start", start, START_MODES)
        if render_mode != "rgb_array":
            raise ValueError(f"render_mode must be 'rgb_array', got {render_mode!r}")
        if int(episode_steps) < 1:
            raise ValueError(f"episode_steps must be >= 1, got {episode_steps!r}")
        self.syringe_ml = int(syringe_ml)
        self.controller_config = controller
        self.servo = servo  # ServoSettings, None = the defaults
        self.tracking = tracking  # MarkerTrackingSettings, None = the defaults
        self.pose_range = pose_range  # SyringePoseRange, None = the defaults
        self.pose_offset = pose_offset  # SyringePoseOffset, None = no shift
        self.press_friction = press_friction  # thumb-rest friction, None = the scene's
        self.start = start
        self.fixed_camera_hw = (int(fixed_camera_hw[0]), int(fixed_camera_hw[1]))
        self.tactile_hw = (int(tactile_hw[0]), int(tactile_hw[1]))
        self._next_seed = int(seed)
        self._max_episode_steps = int(episode_steps)  # lerobot-eval reads this name for its step limit
        self.outcome_dir = outcome_dir
        self.render_mode = render_mode
        check_render_hw(*render_hw)
        self.render_hw = (int(render_hw[0]), int(render_hw[1]))
        self.task = f"{ENV_TYPE}_{self.syringe_ml}ml"
        self.task_description = (
            f"Inject with the {self.syringe_ml} mL syringe: grasp its flange with the index and middle "
            "fingers and press the plunger fully with the thumb"
        )
        cams = OrderedDict(
            (
                cam,
                spaces.Box(0, 255, (*(self.fixed_camera_hw if cam == FIXED_CAMERA else self.tactile_hw), 3), np.uint8),
            )
            for cam in CAMERAS
        )
        # OrderedDict keeps the dataset's key order (a plain dict would be sorted by gymnasium).
        self.observation_space = spaces.Dict(
            OrderedDict(
                pixels=spaces.Dict(cams),
                agent_pos=spaces.Box(-np.inf, np.inf, (STATE_DIM,), np.float32),
            )
        )
        # Unbounded on purpose: the controller clips joint targets to the limits and F_d to [0, max].
        self.action_space = spaces.Box(-np.inf, np.inf, (ACTION_DIM,), np.float32)
        self.sim = None
        self.controller = None
        self._tips: tuple[np.ndarray, np.ndarray] | None = None  # last (force N, CoP mm) per finger, for render()
        self._record_path: Path | None = None
        self.last_record: dict | None = None  # the last finished episode's outcome record
        self._reset_episode_stats()

    @property
    def controller_mode(self) -> str:
        return self.controller_config.mode

    # ------------------------------------------------------------------ gym API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        super().reset(seed=seed)
        episode_seed = self._next_seed if seed is None else int(seed)
        self._next_seed = episode_seed + 1
        if self.sim is None:
            self._build(episode_seed)
        else:
            self.sim.reset(seed=episode_seed, start=self.start)
        self.controller.reset()
        self.seed_used = episode_seed
        self._reset_episode_stats()
        obs = self._observe()
        return obs, self._info(outcome=None, step=None)

    def step(self, action):
        if self.sim is None:
            raise RuntimeError("call reset() before step()")
        a = np.asarray(action, dtype=np.float64)
        if a.shape != (ACTION_DIM,):
            raise ValueError(
                f"dextac_syringe expects an action of shape ({ACTION_DIM},) in ACTION_KEYS order "
                f"{list(ACTION_KEYS)} (joint targets rad, F_d N, C_d mm), got shape {a.shape}"
            )
        if self._ended:
            raise RuntimeError("episode has ended; call reset()")
        from lerobot_dextac.rollouts.episodes import apply_action

        # NaN in the action is not an error: the controller holds/falls back per finger and logs it.
        step = apply_action(self.sim, self.controller, a)
        if self._n_steps == 0:
            self._first_action = a.copy()
        self._last_action = a.copy()
        self._n_steps += 1
        self._force_err_sum += np.nan_to_num(np.abs(step.force_error))
        self._force_err_n += np.isfinite(step.force_error)
        self._cop_err_sum += np.nan_to_num(np.linalg.norm(step.cop_error, axis=1))
        self._cop_err_n += np.all(np.isfinite(step.cop_error), axis=1)
        self._fallback_steps += bool(step.fallback)
        trace = self._thumb_trace  # the paper's Figs. 5 and 6 plot the thumb
        trace["force_error_n"].append(_num(step.force_error[0], 3))
        trace["cop_error_mm"].append(_num(float(np.linalg.norm(step.cop_error[0])), 3))
        trace["in_contact"].append(bool(step.in_contact[0]))
        trace["x_p_mm"].append([_num(v * 1000.0, 3) for v in step.x_p[0]])
        trace["x_r_mm"].append([_num(v * 1000.0, 3) for v in step.x_r[0]])
        obs = self._observe()
        terminated = bool(self.sim.monitor.done)
        truncated = not terminated and self._n_steps >= self._max_episode_steps
        outcome = self.sim.monitor.result() if terminated or truncated else None
        info = self._info(outcome=outcome, step=step)
        # The outcome as the reward, at the episode's last step only: stock eval_info.json then carries the
        # paper's F/P/S split in each episode's max_reward (1 success, 0.5 partial, 0 failure).
        reward = 0.0 if outcome is None else OUTCOME_REWARD[outcome.outcome]
        if outcome is not None:
            self._ended = True
            self._write_record(outcome)
        return obs, reward, terminated, truncated, info

    def render(self) -> np.ndarray:
        """What lerobot-eval writes into its videos: the fixed camera at ``render_hw`` (480x640 by
        default, independent of the policy's image size) with each fingertip's measured and commanded
        force and CoP drawn over it (:mod:`lerobot_dextac.envs.eval_video`). HxWx3 uint8."""
        from lerobot_dextac.envs.eval_video import draw_overlay

        if self.sim is None or self._tips is None:
            return np.zeros((*self.render_hw, 3), np.uint8)
        force, cop = self._tips
        nan3 = np.full(len(FINGERS), np.nan)
        last = self._last_action
        f_d = nan3 if last is None else last[FORCE_SLICE]
        c_d = np.full((len(FINGERS), 2), np.nan) if last is None else last[COP_SLICE].reshape(len(FINGERS), 2)
        plunger = float(self.sim.monitor.max_plunger_m / self.sim.spec.stroke_m)
        footer = f"{self.syringe_ml} mL  {self.controller_mode}  step {self._n_steps}  plunger {plunger:.0%}"
        if self._ended and self.last_record is not None:
            footer += f"  {self.last_record.get('outcome', '')}"
        return draw_overlay(self.sim.render_view(self.render_hw), list(FINGERS), force, f_d, cop, c_d, footer)

    def close(self) -> None:
        if self.sim is not None:
            self.sim.close()
            self.sim = None

    # ---------------------------------------------------------------- internals
    def _build(self, seed: int) -> None:
        from lerobot_dextac.controller.tactile_controller import TactileController
        from lerobot_dextac.sim.world import DextacSim, SimConfig

        cfg = SimConfig(
            syringe_ml=self.syringe_ml,
            seed=seed,
            start=self.start,
            mode="deployment",
            fixed_camera_hw=self.fixed_camera_hw,
            tactile_hw=self.tactile_hw,
            render_images=True,
            max_episode_s=self._max_episode_steps / FPS,
        )
        if self.servo is not None:
            cfg.servo = self.servo
        if self.tracking is not None:
            cfg.tracking = self.tracking
        if self.pose_range is not None:
            cfg.pose_range = self.pose_range
        if self.pose_offset is not None:
            cfg.pose_offset = self.pose_offset
        if self.press_friction is not None:
            cfg.thumb_rest_friction = float(self.press_friction)
        self.sim = DextacSim(cfg)
        self.controller = TactileController(self.controller_config, servo=cfg.servo)

    def _reset_episode_stats(self) -> None:
        self._n_steps = 0
        self._first_action: np.ndarray | None = None
        self._last_action: np.ndarray | None = None
        self._ended = False
        self._force_err_sum = np.zeros(len(FINGERS))
        self._force_err_n = np.zeros(len(FINGERS))
        self._cop_err_sum = np.zeros(len(FINGERS))
        self._cop_err_n = np.zeros(len(FINGERS))
        self._fallback_steps = 0
        self._thumb_trace: dict[str, list] = {
            k: [] for k in ("force_error_n", "cop_error_mm", "in_contact", "x_p_mm", "x_r_mm")
        }

    def _observe(self) -> dict:
        state = self.sim.read_state(images=True)
        tips = state.fingertips
        agent_pos = np.concatenate(
            [
                state.joints_rad,
                [tips[f].force_n for f in FINGERS],
                np.concatenate([tips[f].cop_mm for f in FINGERS]),
            ]
        ).astype(np.float32)
        self._tips = (np.array([tips[f].force_n for f in FINGERS]), np.stack([tips[f].cop_mm for f in FINGERS]))
        pixels = OrderedDict([(FIXED_CAMERA, state.fixed_rgb)])
        for cam, (f, side) in zip(TACTILE_CAMERAS, [(f, s) for f in FINGERS for s in ("left", "right")], strict=True):
            pixels[cam] = tips[f].images[side]
        return OrderedDict(pixels=pixels, agent_pos=agent_pos)

    def _info(self, outcome, step) -> dict:
        nan3 = np.full(len(FINGERS), np.nan)
        info = {
            "is_success": bool(outcome is not None and outcome.outcome == "success"),
            "outcome": "" if outcome is None else outcome.outcome,  # "" while undecided
            "reason": "" if outcome is None else outcome.reason,
            "plunger_fraction": float(self.sim.monitor.max_plunger_m / self.sim.spec.stroke_m),
            # Per finger (thumb, index, middle), this step: |F_d - F_t| N and |C_d - C_t| mm (NaN: no reading).
            "force_error_n": nan3 if step is None else np.abs(np.asarray(step.force_error, dtype=np.float64)),
            "cop_error_mm": nan3
            if step is None
            else np.linalg.norm(np.asarray(step.cop_error, dtype=np.float64), axis=1),
            "fallback": "" if step is None else "; ".join(f"{f}: {r}" for f, r in step.fallback.items()),
            "seed": int(self.seed_used),
            "syringe_ml": self.syringe_ml,
        }
        return info

    def episode_record(self, outcome) -> dict:
        """One JSON-able line describing a finished episode (what lerobot-dextac-report reads)."""
        with np.errstate(invalid="ignore", divide="ignore"):
            f_mean = self._force_err_sum / self._force_err_n
            c_mean = self._cop_err_sum / self._cop_err_n
        return {
            "env": ENV_TYPE,
            "syringe_ml": self.syringe_ml,
            "controller": self.controller_mode,
            "cop_force_direction": self.controller_config.cop_force_direction,
            "start": self.start,
            "seed": int(self.seed_used),
            "physics_version": outcome.physics_version,
            # The perturbation this episode ran under (robustness points): the syringe's fixed pose shift and
            # the thumb rest's friction.
            "pose_offset": self.sim.config.pose_offset.as_dict(),
            "press_friction": float(self.sim.config.thumb_rest_friction),
            "outcome": outcome.outcome,
            "success": outcome.outcome == "success",
            "reason": outcome.reason,
            "decided_by": outcome.decided_by,
            "plunger_fraction": outcome.plunger_fraction,
            "barrel_slip_mm": outcome.barrel_slip_mm,
            "t_s": outcome.t_s,
            "n_steps": self._n_steps,
            "mean_force_error_n": {f: _num(v) for f, v in zip(FINGERS, f_mean, strict=True)},
            "mean_cop_error_mm": {f: _num(v) for f, v in zip(FINGERS, c_mean, strict=True)},
            "fallback_steps": self._fallback_steps,
            # Which fingers lost contact during the push (the thumb's: its pad left the plunger's rest).
            "lost_contact": dict(outcome.lost_contact),
            "thumb_max_offset_mm": outcome.thumb_max_offset_mm,
            # Distance of the thumb's contact point on the rest from the plunger axis, mm, per control step.
            "thumb_contact_offset_mm": outcome.thumb_contact_offset_mm,
            # The thumb per control step: F_d - F_t (N), |C_d - C_t| (mm), measured contact, and the
            # controller's eq. 8 position command x_p and tactile-modified x_r (mm, hand base frame).
            "thumb_trace": self._thumb_trace,
            # The policy's first command, ACTION_KEYS order: tells whether an episode started as that seed
            # alone would (a state leak between episodes shows here first).
            "first_action": None if self._first_action is None else [_num(v, 6) for v in self._first_action],
        }

    def _write_record(self, outcome) -> None:
        record = self.episode_record(outcome)
        self.last_record = record
        if self.outcome_dir is None:
            return
        if self._record_path is None:
            d = Path(self.outcome_dir)
            d.mkdir(parents=True, exist_ok=True)
            # One file per env instance (pid + id): vector workers never write to the same file.
            self._record_path = d / f"episodes_{os.getpid()}_{id(self):x}.jsonl"
        with open(self._record_path, "a") as fh:
            fh.write(json.dumps(record) + "\n")


def _num(v: float, digits: int = 4) -> float | None:
    return None if not np.isfinite(v) else round(float(v), digits)
