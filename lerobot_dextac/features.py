"""Names of the DexTac observation and action features: the one contract shared by the simulated
and real robot, the teleoperator, the recorded datasets, the policy and the eval env.

Frames and units:
- joint positions in radians, GX11 joint order (thumb joint1-3, index joint4-7, middle joint8-11);
- ``<finger>.force_n``: fingertip normal force f_z in newtons (eq. 3 of the DexTac paper, scaled by
  the sensor's force gain, see :mod:`lerobot_dextac.tactile.biotip`);
- ``<finger>.cop_x_mm`` / ``cop_y_mm``: centre of pressure (eq. 4, xy only) in millimetres in the
  fingertip sensor frame (origin at the dome centre, +z the outward normal through the apex).
"""

from __future__ import annotations

N_MARKERS = 415  # markers per BioTip (GelStereo BioTip: a 415-point tactile cloud); marker i is the same everywhere
JOINT_NAMES: tuple[str, ...] = tuple(f"joint{i}" for i in range(1, 12))
FINGERS: tuple[str, ...] = ("thumb", "index", "middle")
FINGER_JOINTS: dict[str, tuple[str, ...]] = {
    "thumb": JOINT_NAMES[0:3],
    "index": JOINT_NAMES[3:7],
    "middle": JOINT_NAMES[7:11],
}
STEREO_SIDES: tuple[str, ...] = ("left", "right")

FIXED_CAMERA = "fixed_rgb"

JOINT_KEYS: tuple[str, ...] = tuple(f"{j}.pos" for j in JOINT_NAMES)
FORCE_KEYS: tuple[str, ...] = tuple(f"{f}.force_n" for f in FINGERS)
COP_KEYS: tuple[str, ...] = tuple(f"{f}.{axis}" for f in FINGERS for axis in ("cop_x_mm", "cop_y_mm"))
# Order of the 20-vector used for observation.state and for action.
STATE_KEYS: tuple[str, ...] = JOINT_KEYS + FORCE_KEYS + COP_KEYS
ACTION_KEYS: tuple[str, ...] = STATE_KEYS

N_JOINTS = len(JOINT_KEYS)
N_FORCES = len(FORCE_KEYS)
N_COPS = len(COP_KEYS)
# Slices of the 20-vector: joint part, force part (F_d), CoP part (C_d).
JOINT_SLICE = slice(0, N_JOINTS)
FORCE_SLICE = slice(N_JOINTS, N_JOINTS + N_FORCES)
COP_SLICE = slice(N_JOINTS + N_FORCES, N_JOINTS + N_FORCES + N_COPS)


def tactile_camera(finger: str, side: str) -> str:
    """Name of one tactile image, e.g. ``thumb_tactile_left``."""
    return f"{finger}_tactile_{side}"


TACTILE_CAMERAS: tuple[str, ...] = tuple(tactile_camera(f, s) for f in FINGERS for s in STEREO_SIDES)
CAMERAS: tuple[str, ...] = (FIXED_CAMERA,) + TACTILE_CAMERAS


def marker_cloud_key(finger: str) -> str:
    """Dataset key of a fingertip's (415, 3) marker cloud: int16 displacement dP_i (eq. 1) from the reference
    cloud P_i(0) in 10 um steps, sensor frame (``datasets.schema.decode_marker_cloud`` gives mm); a lost
    marker is stored as 0 and flagged in :func:`marker_valid_key` (no NaN in datasets: stock LeRobot stats
    would turn it into NaN stats)."""
    return f"observation.tactile.{finger}_markers_disp_10um"


def marker_valid_key(finger: str) -> str:
    """Dataset key of a fingertip's (415,) uint8 marker validity mask: 1 tracked, 0 lost (uint8,
    not float32: LeRobot's build_dataset_frame reads 1-D float32 features as named scalars)."""
    return f"observation.tactile.{finger}_markers_valid"


# Dataset key of the per-finger CoP validity flags, (3,) uint8 in FINGERS order: 1 where that fingertip's CoP in
# observation.state (and, frame for frame, in action) is a measured contact location, 0 where there was no
# contact and the CoP holds the defined NO_CONTACT_COP_MM (tactile.biotip.cop_is_valid gives the rule).
COP_VALID_KEY = "observation.tactile.cop_valid"

DEFAULT_IMAGE_HW: tuple[int, int] = (96, 128)  # default (height, width) of every camera; paper: 480x640
PAPER_IMAGE_HW: tuple[int, int] = (480, 640)
FPS = 30
