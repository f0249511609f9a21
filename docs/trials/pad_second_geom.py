"""How often a fingertip pad touches two geoms at once in the teacher's episodes, and what the BioTip reads then.

Per size and finger: the control steps in which the pad presses (normal force > 0.05 N) on more than one geom,
which geoms, and the median ratio of the BioTip's reading to MuJoCo's summed normal force, for steps with one
geom and with more (only steps above 0.5 N). The gel model (`tactile/gel_model.py`) takes each marker's
indentation from the deepest single contact, so a force split over two geoms at one place reads low.

    python docs/trials/pad_second_geom.py SIZE_ML FIRST_SEED N_SEEDS   # the seeds of lerobot-dextac-check
"""

import sys
from collections import Counter

import numpy as np

from lerobot_dextac.features import FINGERS
from lerobot_dextac.rollouts.episodes import taught_action
from lerobot_dextac.scripts.check import DEMO_SEED_OFFSET
from lerobot_dextac.sim.teacher import ScriptedTeacher
from lerobot_dextac.sim.world import DextacSim, SimConfig

FORCE_INDEX = 11  # the thumb's F_d in the taught action; index and middle follow

size_ml, first, n = int(sys.argv[1]), int(sys.argv[2]), int(sys.argv[3])
steps = []  # (seed, finger, geoms, summed normal force N, BioTip reading N)
for seed in range(first, first + n):
    sim = DextacSim(SimConfig(syringe_ml=size_ml, seed=seed + DEMO_SEED_OFFSET, render_images=False, mode="teaching"))
    teacher = ScriptedTeacher(sim)
    while sim.n_steps < 400 and not sim.monitor.done:
        sim.step(applied=teacher.apply)
        action = taught_action(sim)
        for k, finger in enumerate(FINGERS):
            per_geom = Counter()
            for c in sim.contacts()[finger]:
                f_n = float(-(c.force_on_pad_n @ c.normal_into_object))
                if f_n > 0.05:
                    per_geom[sim.model.geom(c.geom).name] += f_n
            if per_geom:
                reading_n = float(action[FORCE_INDEX + k])
                steps.append((seed, finger, tuple(sorted(per_geom)), sum(per_geom.values()), reading_n))
    sim.close()


def median_ratio(rows):
    r = [sensed / total for _, _, _, total, sensed in rows if total > 0.5]
    return f"{np.median(r):.2f}" if r else "-"


for finger in FINGERS:
    rows = [s for s in steps if s[1] == finger]
    multi = [s for s in rows if len(s[2]) > 1]
    print(f"{size_ml} mL {finger}: {len(multi)} of {len(rows)} pressing steps on >1 geom "
          f"({Counter('+'.join(s[2]) for s in multi)}), in {len({s[0] for s in multi})} of {n} episodes; "
          f"reading / summed force, median: one geom {median_ratio([s for s in rows if len(s[2]) == 1])}, "
          f"more {median_ratio(multi)}; summed force then {[round(s[3], 1) for s in multi][:6]} N")
