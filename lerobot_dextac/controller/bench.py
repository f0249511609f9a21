"""Timing of one tactile-controller step (three fingers), for ``lerobot-dextac-bench``."""

from __future__ import annotations

import time

import numpy as np


def _inputs(kin, rng: np.random.Generator, n: int) -> list[tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]]:
    """Grasp-like inputs: flexed fingers (middle of the joint range ± 0.3 rad), q_d a few hundredths of
    a radian from q_t, 1-4 N force targets, 1.5 N measured force (in contact) and ±2 mm CoP errors, so
    every finger runs the force and CoP terms and the IK."""
    mid = 0.5 * (kin.lower + kin.upper)
    out = []
    for _ in range(n):
        q_t = kin.clip(mid + rng.uniform(-0.3, 0.3, mid.shape))
        q_d = kin.clip(q_t + rng.uniform(-0.03, 0.03, mid.shape))
        action = np.concatenate([q_d, rng.uniform(1.0, 4.0, 3), rng.uniform(-2.0, 2.0, 6)])
        out.append((q_t, action, np.full(3, 1.5), rng.uniform(-2.0, 2.0, (3, 2))))
    return out


def run_controller_bench(
    n_steps: int = 300, modes: tuple[str, ...] = ("position", "force", "force_cop"), seed: int = 1000
) -> dict:
    """Time ``TactileController.step`` per mode on ``n_steps`` grasp-like inputs (after a warm-up).

    Returns {"controller_<mode>_ms_per_step": mean ms, "controller_<mode>_median_ms": median ms,
    "controller_<mode>_p95_ms": 95th percentile ms,
    "controller_<mode>_hold_fraction": fraction of finger-steps that fell back to hold, ...,
    "controller_build_s": model construction time in s, "controller_n_steps": n_steps}.
    """
    from lerobot_dextac.controller.kinematics import HandKinematics
    from lerobot_dextac.controller.tactile_controller import TactileController, TactileControllerConfig

    t0 = time.perf_counter()
    kin = HandKinematics()
    build_s = time.perf_counter() - t0
    inputs = _inputs(kin, np.random.default_rng(seed), n_steps)
    result: dict = {"controller_build_s": build_s, "controller_n_steps": n_steps, "controller_seed": seed}
    for mode in modes:
        ctrl = TactileController(TactileControllerConfig(mode=mode), kinematics=kin)
        for args in inputs[: min(20, n_steps)]:  # warm-up
            ctrl.step(*args)
        times = np.empty(n_steps)
        holds = 0
        for k, args in enumerate(inputs):
            t = time.perf_counter()
            out = ctrl.step(*args)
            times[k] = time.perf_counter() - t
            holds += sum(m == "hold" for m in out.finger_modes)
        result[f"controller_{mode}_ms_per_step"] = float(times.mean() * 1e3)
        # The median resists scheduler noise on a shared machine; the mean and p95 do not.
        result[f"controller_{mode}_median_ms"] = float(np.median(times) * 1e3)
        result[f"controller_{mode}_p95_ms"] = float(np.percentile(times, 95) * 1e3)
        result[f"controller_{mode}_hold_fraction"] = holds / (3 * n_steps)
    return result


if __name__ == "__main__":
    for key, value in run_controller_bench().items():
        print(f"{key}: {value:.4g}" if isinstance(value, float) else f"{key}: {value}")
