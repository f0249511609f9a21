"""The physics version: a short hash of every physical figure the simulated task runs with.

Results of different physics never share a table, so every outcome record carries this version
(``sim.outcome.Outcome.to_dict``) and the reports group and label by it. It hashes:

- the MuJoCo version (the engine decides contacts);
- the compiled models of hand, scene and each syringe size (at the pose of seed 0): every numeric
  array of ``mujoco.MjModel`` and its solver options, rounded to 30 bits of mantissa so that the last
  bits of one CPU's arithmetic do not change it, and names and comments not at all;
- the module-level constants (upper-case names) of the modules that hold the task's physics and its
  outcome rules: the gel and BioTip equations, the tracker, the servos, the syringes and their pose
  ranges, the scene builder, the outcome monitor;
- the physics fields of the episode's ``SimConfig`` (press friction, axis tilt, servo gain scale, servo
  and tracker settings, episode length), so a sensitivity sweep's points each get their own version.

What is not physics stays out: seeds, image sizes, the teaching/deployment mode, the start, the teacher's
style, the syringe offset a robustness point adds (``pose_offset``; each record states its own offset).
"""

from __future__ import annotations

import dataclasses
import functools
import hashlib
import json

import numpy as np

# Fields of SimConfig that are not physics (the rest are hashed).
NOT_PHYSICS = ("syringe_ml", "seed", "start", "mode", "fixed_camera_hw", "tactile_hw", "render_images",
               "extra_syringe_offset_m", "pose_offset", "teacher_variation")
VERSION_CHARS = 12


def _plain(value):
    """JSON-able, rounded form of a constant (arrays and floats to 9 significant digits)."""
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        return {f.name: _plain(getattr(value, f.name)) for f in dataclasses.fields(value)}
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in sorted(value.items(), key=lambda kv: str(kv[0]))}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, (bool, np.bool_)):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(f"{float(value):.9g}")
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, str):
        return value
    return None  # functions, classes, modules: not figures


def _model_digest(model) -> str:
    """sha256 of a compiled MjModel's numeric arrays and options, rounded (see the module doc)."""
    h = hashlib.sha256()
    for name in sorted(dir(model)):
        if name.startswith("_") or name in ("names", "paths", "text_data", "name_adr"):
            continue
        try:
            value = getattr(model, name)
        except Exception:  # noqa: BLE001 - a property that needs more than the model
            continue
        if isinstance(value, np.ndarray) and value.dtype.kind in "fiub" and not name.startswith("name_"):
            h.update(name.encode())
            if value.dtype.kind == "f":  # mantissa to 30 bits (about 9 digits), exponent kept
                mantissa, exponent = np.frexp(value.astype(np.float64))
                h.update(np.round(mantissa * 2.0**30).astype(np.int64).tobytes() + exponent.astype(np.int64).tobytes())
            else:
                h.update(np.ascontiguousarray(value).tobytes())
    opt = model.opt
    for name in sorted(dir(opt)):
        if not name.startswith("_"):
            value = getattr(opt, name)
            if isinstance(value, (int, float, np.ndarray)):
                h.update(name.encode() + json.dumps(_plain(value)).encode())
    return h.hexdigest()


@functools.cache
def _module_constants() -> dict:
    from lerobot_dextac import servo
    from lerobot_dextac.sim import marker_tracking, outcome, scene, syringe
    from lerobot_dextac.tactile import biotip, gel_model

    out = {}
    for module in (biotip, gel_model, marker_tracking, servo, syringe, scene, outcome):
        out[module.__name__] = {k: _plain(v) for k, v in sorted(vars(module).items())
                                if k.lstrip("_").isupper() and _plain(v) is not None}
    return out


@functools.cache
def _models() -> dict:
    from lerobot_dextac.sim.scene import build_model
    from lerobot_dextac.sim.syringe import SIZES_ML, sample_pose, syringe_spec

    return {str(ml): _model_digest(build_model(syringe_spec(ml), sample_pose(syringe_spec(ml), 0))) for ml in SIZES_ML}


def physics_constants(config=None) -> dict:
    """Everything :func:`physics_version` hashes, as a JSON-able dict (``config``: a ``SimConfig``, None for
    the defaults)."""
    import mujoco

    from lerobot_dextac.sim.world import SimConfig

    cfg = config if config is not None else SimConfig()
    sim = {f.name: _plain(getattr(cfg, f.name)) for f in dataclasses.fields(cfg) if f.name not in NOT_PHYSICS}
    return {"mujoco": mujoco.__version__, "models": _models(), "constants": _module_constants(), "sim_config": sim}


@functools.lru_cache(maxsize=64)
def _version_of(key: str) -> str:
    return hashlib.sha256(key.encode()).hexdigest()[:VERSION_CHARS]


def physics_version(config=None) -> str:
    """12 hex digits naming the physics of ``config`` (a ``SimConfig``; None: the defaults)."""
    return _version_of(json.dumps(physics_constants(config), sort_keys=True))
