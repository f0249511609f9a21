"""A headless machine renders without the user naming MuJoCo's OpenGL backend."""

import os
import subprocess
import sys

RENDER = ("from lerobot_dextac.sim.world import DextacSim, SimConfig; "
          "sim = DextacSim(SimConfig(syringe_ml=30, seed=0)); print(sim.render_fixed().shape); sim.close()")


def _env(**extra):
    env = {k: v for k, v in os.environ.items() if k not in ("MUJOCO_GL", "DISPLAY")}
    return {**env, **extra}


def test_the_sim_renders_without_mujoco_gl_or_a_display():
    run = subprocess.run([sys.executable, "-c", RENDER], capture_output=True, text=True, timeout=120, env=_env())
    assert run.returncode == 0, run.stderr[-2000:]
    assert "(96, 128, 3)" in run.stdout


def test_a_backend_the_user_names_is_kept():
    code = "import lerobot_dextac, os; print(os.environ['MUJOCO_GL'])"
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60,
                         env=_env(MUJOCO_GL="osmesa"))
    assert run.stdout.strip() == "osmesa", run.stderr[-2000:]
