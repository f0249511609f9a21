"""A replay of one check demonstration through the tactile controller, every 0.2 s: plunger and rail (mm), rod
tilt (deg, where the rod rocks), the thumb's force along and across the axis from MuJoCo's contacts, the
BioTip's reading and the taught F_d (N), the index and middle forces along the axis (N), the thumb's offset.

    python docs/trials/trace_replay.py SIZE_ML SEED MODE [THUMB_REST_FRICTION]
"""

import sys

import numpy as np

from lerobot_dextac.controller.tactile_controller import TactileController, TactileControllerConfig
from lerobot_dextac.rollouts.episodes import apply_action, run_teacher_episode
from lerobot_dextac.scripts.check import DEMO_SEED_OFFSET, replay_config
from lerobot_dextac.sim.world import DextacSim, SimConfig

size_ml, seed, mode = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
overrides = {"thumb_rest_friction": float(sys.argv[4])} if len(sys.argv) > 4 else {}  # the replay's, not the demo's
demo = run_teacher_episode(SimConfig(syringe_ml=size_ml, seed=seed + DEMO_SEED_OFFSET, render_images=False))
cfg = SimConfig(**{**replay_config(size_ml, seed, overrides, None).__dict__, "mode": "deployment"})
sim = DextacSim(cfg)
controller = TactileController(TactileControllerConfig(mode=mode), servo=cfg.servo)
m, d = sim.model, sim.data
names = [m.joint(i).name for i in range(m.njnt)]
tilt = [m.jnt_qposadr[m.joint(n).id] for n in ("plunger_tilt_x", "plunger_tilt_y") if n in names]
syringe = m.body("syringe").id
print("t_s plunger_mm rail_mm " + ("tilt_x tilt_y " if tilt else "")
      + "thumb_along thumb_across sensed F_d index_along middle_along offset_mm")
while sim.n_steps < 450 and not sim.monitor.done:
    action = demo.actions[min(sim.n_steps, len(demo.actions) - 1)]
    apply_action(sim, controller, action)
    if sim.n_steps % 6:
        continue
    axis = d.xmat[syringe].reshape(3, 3)[:, 2]
    force = {f: sum((c.force_on_pad_n for c in cs), np.zeros(3)) for f, cs in sim.contacts().items()}
    along = -float(force["thumb"] @ axis)
    across = float(np.linalg.norm(force["thumb"] + along * axis))
    row = [sim.n_steps / 30, sim.plunger_m * 1000, sim.rail_m * 1000, *[np.degrees(d.qpos[k]) for k in tilt],
           along, across, sim.tactile()["thumb"].force_n, action[11], force["index"] @ axis,
           force["middle"] @ axis, (sim.thumb_rest_contact_offset_m() or 0.0) * 1000]
    print(" ".join(f"{v:7.3f}" for v in row))
sim.close()
print(sim.monitor.result().to_dict()["reason"])
