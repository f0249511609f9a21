"""Cost of one simulated 30 Hz control step, split into its parts, on one core."""

from __future__ import annotations

import os
import time
from dataclasses import dataclass

import numpy as np

from lerobot_dextac.bench import check_at_least


@dataclass
class SimBenchOptions:
    """How ``--sim=true`` times the simulation (``--sim_options.*``)."""

    # Control steps (30 Hz) of a teaching episode timed per image size; more steps, steadier medians.
    steps: int = 150

    def __post_init__(self) -> None:
        check_at_least("sim_options.steps", self.steps, 1)


def _one_core() -> None:
    os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        import cv2

        cv2.setNumThreads(1)
    except ImportError:  # pragma: no cover
        pass


def run_sim_bench(hw: tuple[int, int] = (96, 128), n_steps: int = 150, syringe_ml: int = 30,
                  seed: int = 1000) -> dict:
    """Times physics (16 substeps), the three gel models, the fixed-camera render and the six tactile
    images for ``n_steps`` control steps of a teaching episode (contacts present for most of them);
    ``seed`` draws the teacher's style and the syringe (figures: >= 1000)."""
    _one_core()
    import mujoco

    from lerobot_dextac.sim.teacher import ScriptedTeacher
    from lerobot_dextac.sim.world import CONTROL_HZ, DextacSim, SimConfig

    sim = DextacSim(SimConfig(syringe_ml=syringe_ml, seed=seed, mode="teaching", fixed_camera_hw=hw, tactile_hw=hw))
    teacher = ScriptedTeacher(sim)
    sim.render_fixed()  # create the renderer outside the timing
    sim.render_tactile()
    parts = {"physics": [], "gel": [], "fixed_render": [], "tactile_images": []}
    for _ in range(n_steps):
        t0 = time.perf_counter()
        sim.step(applied=teacher.apply)
        t1 = time.perf_counter()
        clouds = sim.marker_clouds()
        sim.tactile()
        t2 = time.perf_counter()
        sim.render_fixed()
        t3 = time.perf_counter()
        sim.render_tactile(clouds)
        t4 = time.perf_counter()
        for k, v in zip(parts, (t1 - t0, t2 - t1, t3 - t2, t4 - t3), strict=False):
            v_ms = v * 1000.0
            parts[k].append(v_ms)
    out = {f"sim_{hw[0]}x{hw[1]}_{k}_ms": float(np.median(v)) for k, v in parts.items()}
    total = float(np.median(np.sum([parts[k] for k in parts], axis=0)))
    out[f"sim_{hw[0]}x{hw[1]}_step_total_ms"] = total
    out[f"sim_{hw[0]}x{hw[1]}_real_time_factor"] = (1000.0 / CONTROL_HZ) / total
    out["sim_seed"] = seed
    out["mujoco_version"] = mujoco.__version__
    sim.close()
    return out
