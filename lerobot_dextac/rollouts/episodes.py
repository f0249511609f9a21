"""Whole episodes on the simulated hand: a taught demonstration, and its replay through the deployment
pipeline (position servos, optionally with the tactile controller). Used by the physics check and the
scripted-policy evaluation."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from lerobot_dextac.features import FINGERS
from lerobot_dextac.sim.outcome import Outcome
from lerobot_dextac.sim.teacher import ScriptedTeacher
from lerobot_dextac.sim.world import CONTROL_HZ, DextacSim, SimConfig

REPLAY_MODES = ("position", "force", "force_cop")


def taught_action(sim: DextacSim) -> np.ndarray:
    """The DexTac action of the current instant: joint positions, measured forces (N) and CoPs (mm),
    in the order of :data:`lerobot_dextac.features.ACTION_KEYS`."""
    tips = sim.tactile()
    forces = [tips[f].force_n for f in FINGERS]
    cops = np.concatenate([tips[f].cop_mm for f in FINGERS])
    return np.concatenate([sim.joint_positions(), forces, cops]).astype(np.float64)


@dataclass
class EpisodeResult:
    outcome: Outcome
    actions: np.ndarray  # (T, 20) the taught (or commanded) actions, one per control step
    force_error_n: list[np.ndarray] = field(default_factory=list)  # per step (3,), replays only
    cop_error_mm: list[np.ndarray] = field(default_factory=list)  # per step (3, 2), replays only


def run_teacher_episode(config: SimConfig) -> EpisodeResult:
    cfg = SimConfig(**{**config.__dict__, "mode": "teaching"})
    sim = DextacSim(cfg)
    teacher = ScriptedTeacher(sim)
    actions = []
    max_steps = int(cfg.max_episode_s * CONTROL_HZ)
    while sim.n_steps < max_steps and not sim.monitor.done:
        sim.step(applied=teacher.apply)
        actions.append(taught_action(sim))
    sim.close()
    return EpisodeResult(outcome=sim.monitor.result(), actions=np.asarray(actions))


def apply_action(sim: DextacSim, controller, action: np.ndarray):
    """One deployment control step: read the BioTips, turn the 20-vector ``action`` (ACTION_KEYS order:
    joint targets rad, F_d N, C_d mm) into joint targets with ``controller`` (a
    :class:`~lerobot_dextac.controller.tactile_controller.TactileController`) and advance ``sim`` by one
    30 Hz step. Returns the controller's :class:`ControllerStep` (errors, fallbacks). Shared by the
    replays here and the ``dextac_syringe`` eval env, so both drive the hand the same way."""
    tips = sim.tactile()
    force = np.array([tips[f].force_n for f in FINGERS])
    cop = np.stack([tips[f].cop_mm for f in FINGERS])
    step = controller.step(sim.joint_positions(), action, force, cop)
    sim.step(q_target=step.q_target)
    return step


def replay_episode(
    config: SimConfig, actions: np.ndarray, mode: str = "position", controller_config=None
) -> EpisodeResult:
    """Replay taught actions on the deployment hand. ``position``: joint targets only; ``force`` /
    ``force_cop``: through the tactile controller (eq. 9, and eq. 10 with CoP). After the last action the
    final one is held until the episode ends (15 s) or its outcome is decided."""
    if mode not in REPLAY_MODES:
        raise ValueError(f"unknown replay mode {mode!r}; allowed: {list(REPLAY_MODES)}")
    from lerobot_dextac.controller.tactile_controller import TactileController, TactileControllerConfig

    cfg = SimConfig(**{**config.__dict__, "mode": "deployment"})
    sim = DextacSim(cfg)
    ctrl_cfg = controller_config or TactileControllerConfig()
    ctrl_cfg = TactileControllerConfig(**{**ctrl_cfg.__dict__, "mode": mode})
    controller = TactileController(ctrl_cfg, servo=cfg.servo)
    result = EpisodeResult(outcome=None, actions=np.asarray(actions))  # type: ignore[arg-type]
    max_steps = int(cfg.max_episode_s * CONTROL_HZ)
    while sim.n_steps < max_steps and not sim.monitor.done:
        action = actions[min(sim.n_steps, len(actions) - 1)]
        step = apply_action(sim, controller, action)
        result.force_error_n.append(step.force_error)
        result.cop_error_mm.append(step.cop_error)
    sim.close()
    result.outcome = sim.monitor.result()
    return result
