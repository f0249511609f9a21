"""Builds the MuJoCo model of one episode: hand + scene from the MJCF assets, the syringe from its
:class:`~lerobot_dextac.sim.syringe.SyringeSpec` and pose, added through ``mujoco.MjSpec``."""

from __future__ import annotations

from pathlib import Path

import mujoco
import numpy as np

from lerobot_dextac.sim.syringe import SyringePose, SyringeSpec

ASSETS_DIR = Path(__file__).resolve().parent / "assets"
HAND_XML = ASSETS_DIR / "gx11_hand.xml"
SCENE_XML = ASSETS_DIR / "scene_syringe.xml"

# The syringe sits in a holder that lets it slide along its axis only (a clip on a rail): slipping
# from the grasp shows as the barrel sliding away from the fingers. The clip's friction holds an
# ungrasped syringe against gravity but not against a thumb push.
RAIL_FRICTION_N = 0.35
RAIL_DAMPING_NS_PER_M = 2.0
RAIL_RANGE_M = 0.04
SYRINGE_FRICTION = 0.5  # polypropylene against the gel pad's silicone sheath (pad friction wins, see MJCF)
# The thumb rest is a smooth moulded polypropylene disc; silicone on polypropylene grips at about 0.7
# (a figure within the 0.4-1.2 that the sensitivity sweep covers), and this friction wins over the
# pad's (higher geom priority). A push that leans more than atan(0.7) = 35 degrees off the disc's normal
# slides the thumb across it: the eq. (9) push along the fingertip axis leans 15-21 degrees off the
# plunger axis, inside that cone.
THUMB_REST_FRICTION = 0.7
SYRINGE_RGBA = (0.92, 0.94, 0.97, 0.55)
PLUNGER_RGBA = (0.55, 0.75, 0.95, 1.0)
# Joint friction is a soft constraint in MuJoCo: with the default impedance a light plunger pushed
# through a finger creeps at a fraction of its breakaway force (a 0.4 N push moved a 1.8 N plunger at
# 9 mm/s). A near-hard impedance and a short time constant make frictionloss act as real stiction.
_STICTION = dict(solref_friction=[0.002, 1.0], solimp_friction=[0.999, 0.9999, 0.001, 0.5, 2.0], armature=0.02)


# The stopper hits the barrel's end: a rigid stop. MuJoCo's default limit impedance (solref 0.02 s) lets
# a light plunger pushed with a few newtons sink ~5 mm past it (measured 103-117 % of the stroke). The
# shortest stable time constant (2 timesteps) and a near-hard impedance hold it within 0.3 mm at 15 N
# once settled (docs/physics.md).
_HARD_STOP = dict(solref_limit=[0.0042, 1.0], solimp_limit=[0.99, 0.9995, 0.0005, 0.5, 2.0])


def thumb_rest_contact(friction: float = THUMB_REST_FRICTION) -> dict:
    """Contact parameters of the thumb rest (``MjSpec`` geom keywords). Its priority is above the pad's, so
    its friction, and MuJoCo's default softness, decide the thumb's contact (sim/contact_check.py measures
    them with the scene's solver settings)."""
    return dict(friction=[friction, 0.005, 0.0001], condim=4, priority=2)


def _quat(rotation: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(rotation, dtype=np.float64).reshape(9))
    return q


def build_model(spec: SyringeSpec, pose: SyringePose, scene_xml: Path | str = SCENE_XML,
                thumb_rest_friction: float = THUMB_REST_FRICTION) -> mujoco.MjModel:
    scene_xml = Path(scene_xml)
    if not scene_xml.is_file():
        raise FileNotFoundError(f"scene MJCF not found: {scene_xml} (expected an .xml file such as {SCENE_XML})")
    mj = mujoco.MjSpec.from_file(str(scene_xml))
    body = mj.worldbody.add_body(name="syringe", pos=pose.origin_m, quat=_quat(pose.rotation))
    body.add_joint(
        name="syringe_rail", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1],
        range=[-RAIL_RANGE_M, RAIL_RANGE_M], frictionloss=RAIL_FRICTION_N, damping=RAIL_DAMPING_NS_PER_M,
        **_STICTION,
    )
    common = dict(friction=[SYRINGE_FRICTION, 0.005, 0.0001], rgba=SYRINGE_RGBA, condim=4)
    body.add_geom(
        name="flange", type=mujoco.mjtGeom.mjGEOM_BOX,
        size=[spec.flange_half_width_m, spec.flange_half_depth_m, spec.flange_thickness_m / 2],
        pos=[0, 0, -spec.flange_thickness_m / 2], mass=spec.barrel_mass_kg * 0.2, **common,
    )
    body.add_geom(
        name="barrel", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[spec.barrel_outer_radius_m, spec.barrel_length_m / 2, 0],
        pos=[0, 0, spec.barrel_length_m / 2], mass=spec.barrel_mass_kg * 0.8, **common,
    )
    plunger = body.add_body(name="plunger", pos=[0, 0, 0])
    plunger.add_joint(
        name="plunger_slide", type=mujoco.mjtJoint.mjJNT_SLIDE, axis=[0, 0, 1], range=[0, spec.stroke_m],
        frictionloss=spec.breakaway_n, damping=spec.flow_damping_ns_per_m, **_STICTION, **_HARD_STOP,
    )
    # The thumb press is a flat moulded disc with a square edge, as on common disposable syringes: the
    # thumb slips only by physics, a push that leans past the friction cone or a contact that rolls over
    # the edge (the pad's sphere then touches the rim).
    plunger.add_geom(
        name="thumb_rest", type=mujoco.mjtGeom.mjGEOM_CYLINDER,
        size=[spec.rest_radius_m, spec.rest_thickness_m / 2, 0],
        pos=[0, 0, -spec.rest_gap_m + spec.rest_thickness_m / 2],
        mass=spec.plunger_mass_kg * 0.3, **{**common, "rgba": PLUNGER_RGBA, **thumb_rest_contact(thumb_rest_friction)},
    )
    rod_len = spec.rest_gap_m + 0.01 - spec.rest_thickness_m  # from the disc's distal face
    plunger.add_geom(
        name="rod", type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[spec.rod_radius_m, rod_len / 2, 0],
        pos=[0, 0, -spec.rest_gap_m + spec.rest_thickness_m + rod_len / 2], mass=spec.plunger_mass_kg * 0.7,
        **{**common, "rgba": PLUNGER_RGBA},
    )
    # The rod runs through the flange and barrel: no contact between the two syringe bodies, and
    # none between the syringe and the (static) hand base.
    mj.add_exclude(bodyname1="syringe", bodyname2="plunger")
    mj.add_exclude(bodyname1="base", bodyname2="syringe")
    mj.add_exclude(bodyname1="base", bodyname2="plunger")
    return mj.compile()
