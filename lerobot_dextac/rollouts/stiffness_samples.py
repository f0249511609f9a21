"""What the servo-stiffness estimate (:mod:`lerobot_dextac.controller.stiffness_estimate`) fits, logged on the
simulated hand as the real hand would log it."""

from __future__ import annotations

import numpy as np

from lerobot_dextac.controller.stiffness_estimate import StiffnessSamples
from lerobot_dextac.features import FINGERS
from lerobot_dextac.rollouts.episodes import run_teacher_episode
from lerobot_dextac.sim.world import CONTROL_HZ, DextacSim, SimConfig


def sim_samples(size_ml: int, seed: int, tracking=None) -> StiffnessSamples:
    """Position-mode replay of a taught demonstration on the simulated hand (seed's pose), logging what
    the real hand would log: commanded and measured joints, joint speeds, BioTip forces."""
    kw = {} if tracking is None else {"tracking": tracking}
    demo = run_teacher_episode(SimConfig(syringe_ml=size_ml, seed=seed, render_images=False, **kw))
    sim = DextacSim(SimConfig(syringe_ml=size_ml, seed=seed, render_images=False, mode="deployment", **kw))
    rows = {"q_cmd": [], "q_meas": [], "qd_meas": [], "force_n": []}
    for t in range(int(sim.config.max_episode_s * CONTROL_HZ)):
        q_cmd = demo.actions[min(t, len(demo.actions) - 1), :11]
        sim.step(q_target=q_cmd)
        tips = sim.tactile()
        rows["q_cmd"].append(np.clip(q_cmd, sim.lower, sim.upper))
        rows["q_meas"].append(sim.joint_positions())
        rows["qd_meas"].append(sim.joint_velocities())
        rows["force_n"].append([tips[f].force_n for f in FINGERS])
        if sim.monitor.done:
            break
    sim.close()
    return StiffnessSamples(**{k: np.asarray(v, dtype=np.float64) for k, v in rows.items()})
