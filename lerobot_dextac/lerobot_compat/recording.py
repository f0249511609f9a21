"""Reaches into lerobot-record's episode announcements and live display.

The table of every reach, with its upstream fix: :mod:`lerobot_dextac.lerobot_compat`.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Callable

logger = logging.getLogger(__name__)


# lerobot-record announces each episode with log_say(f"Recording episode {n}") -> logging.info, right
# before its record loop. Only that exact wording counts.
_ANNOUNCEMENT = re.compile(r"^Recording episode (\d+)$")


class _EpisodeListener(logging.Handler):
    def __init__(self):
        super().__init__(level=logging.INFO)
        self.callback: Callable[[int], None] | None = None

    def emit(self, record: logging.LogRecord) -> None:
        if record.levelno != logging.INFO or self.callback is None:
            return
        try:
            match = _ANNOUNCEMENT.match(str(record.getMessage()))
        except Exception:  # a foreign record that cannot be formatted is none of our business
            return
        if match:
            self.callback(int(match.group(1)))


_LISTENER = _EpisodeListener()


def listen_for_episode_announcements(callback: Callable[[int], None]) -> None:
    """Call ``callback(episode_index)`` when lerobot-record starts an episode. Idempotent; re-attaches to
    the root logger (LeRobot's ``init_logging`` clears its handlers)."""
    _LISTENER.callback = callback
    root = logging.getLogger()
    if _LISTENER not in root.handlers:
        root.addHandler(_LISTENER)


def stop_listening_for_episode_announcements() -> None:
    logging.getLogger().removeHandler(_LISTENER)


def add_views_to_live_display(views: list) -> bool:
    """Put ``views`` beside the layout ``lerobot-record --display_data`` sends (LeRobot keeps it on
    ``log_rerun_data.blueprint`` once the first frame is logged). False until that layout exists."""
    import rerun.blueprint as rrb
    from lerobot.utils import rerun_visualization

    theirs = getattr(rerun_visualization.log_rerun_data, "blueprint", None)
    if theirs is None:
        return False
    import rerun as rr

    rr.send_blueprint(rrb.Blueprint(rrb.Horizontal(theirs.root_container, rrb.Grid(*views))))
    return True


# ---------------------------------------------------------------- array features through lerobot-record
# LeRobot 0.6.1's lerobot-record folds a robot's features with ``hw_to_dataset_features`` (a ``float`` is a
# state entry, any tuple a camera, anything else dropped) and fills frames with ``build_dataset_frame``
# (1-D float32 vectors and images only), and it tells the robot nothing about the dataset. Three names of
# ``lerobot.scripts.lerobot_record`` are wrapped (and ``combine_feature_dicts``, which would take a 1-D array
# with ``names: None`` for a named vector and fail), nothing else (other scripts keep LeRobot's functions):
# a robot feature whose value is a dataset feature spec (``{"dtype", "shape", "names"}``) becomes the
# dataset feature ``observation.<key>`` and its value is copied into the frame; listeners registered with
# :func:`on_record_dataset` see the dataset once it is created or resumed, before the first episode.
# With ``--display_data``, ``log_visualization_data`` is wrapped too: LeRobot's rerun logger draws any 2-D
# array as an image and logs a 1-D one as one series per element, so a (415, 3) marker cloud would be a grey
# 415x3 picture and a marker mask 415 plotted series. Such specs are left out of the display (the robot
# draws the clouds itself as 3-D points); a 1-D spec with a name per element (the CoP flags) is shown.

_RECORD_MODULE = "lerobot.scripts.lerobot_record"
_RECORD_NAMES = ("aggregate_pipeline_dataset_features", "combine_feature_dicts", "build_dataset_frame",
                 "VideoEncodingManager", "log_visualization_data")
_DATASET_LISTENERS: dict[int, Callable] = {}
_NOT_DISPLAYED: set[str] = set()  # robot feature keys of array specs LeRobot's live display cannot draw


def is_feature_spec(value) -> bool:
    """A robot feature declared as a ready dataset feature (an array of a given dtype and shape)."""
    return isinstance(value, dict) and "dtype" in value and "shape" in value


def is_named_vector(spec: dict) -> bool:
    """A 1-D array spec with a name per element: LeRobot's live display plots it as one series per name."""
    names = spec.get("names")
    return len(spec["shape"]) == 1 and names is not None and len(names) == spec["shape"][0]


def on_record_dataset(key: int, callback: Callable | None) -> None:
    """``callback(dataset)`` when lerobot-record has created or resumed its dataset (None: stop)."""
    if callback is None:
        _DATASET_LISTENERS.pop(key, None)
    else:
        _DATASET_LISTENERS[key] = callback


def install_record_array_features() -> bool:
    """Wrap lerobot-record's feature folding, frame building and dataset start (see above) if
    ``lerobot.scripts.lerobot_record`` is loaded. Idempotent; False when it is not loaded or its layout
    is not the one this was written for (then LeRobot's stay, and array features are dropped as before)."""
    import sys

    mod = sys.modules.get(_RECORD_MODULE)
    if mod is None:
        return False
    if getattr(mod, "_dextac_array_features", False):
        return True
    if not all(callable(getattr(mod, n, None)) for n in _RECORD_NAMES):
        logger.warning("lerobot_dextac: %s lacks one of %s; array robot features are not recorded",
                       _RECORD_MODULE, list(_RECORD_NAMES))
        return False
    mod.aggregate_pipeline_dataset_features = _with_feature_specs(mod.aggregate_pipeline_dataset_features)
    mod.combine_feature_dicts = _passing_unnamed_arrays(mod.combine_feature_dicts)
    mod.build_dataset_frame = _with_array_values(mod.build_dataset_frame)
    mod.VideoEncodingManager = _announcing_dataset(mod.VideoEncodingManager)
    mod.log_visualization_data = _without_undrawable_arrays(mod.log_visualization_data)
    mod._dextac_array_features = True
    return True


def _with_feature_specs(original):
    import functools

    @functools.wraps(original)
    def aggregate_pipeline_dataset_features(pipeline, initial_features, *, use_videos=True, exclude_images=False,
                                            patterns=None):
        from lerobot.configs import PipelineFeatureType
        from lerobot.utils.constants import OBS_STR

        obs_type = PipelineFeatureType.OBSERVATION
        transformed = pipeline.transform_features(initial_features).get(obs_type, {})
        specs = {k: v for k, v in transformed.items() if is_feature_spec(v)}
        _NOT_DISPLAYED.update(k for k, v in specs.items() if not is_named_vector(v))
        if patterns is not None:
            specs = {k: v for k, v in specs.items() if any(re.search(p, k) for p in patterns)}
        if not specs:
            return original(pipeline, initial_features, use_videos=use_videos, exclude_images=exclude_images,
                            patterns=patterns)
        rest = {t: ({k: v for k, v in f.items() if not is_feature_spec(v)} if t == obs_type else f)
                for t, f in initial_features.items()}
        out = original(pipeline, rest, use_videos=use_videos, exclude_images=exclude_images, patterns=patterns)
        for k, v in specs.items():
            key = k if k.startswith(f"{OBS_STR}.") else f"{OBS_STR}.{k}"
            if key in out:
                raise ValueError(f"robot feature {k!r} gives dataset feature {key!r}, which another feature has")
            names = v.get("names")
            out[key] = {"dtype": str(v["dtype"]), "shape": tuple(int(n) for n in v["shape"]),
                        "names": list(names) if names is not None else None}
        return out

    return aggregate_pipeline_dataset_features


def _passing_unnamed_arrays(original):
    import functools

    @functools.wraps(original)
    def combine_feature_dicts(*dicts):
        def unnamed(v):
            return isinstance(v, dict) and "names" in v and v["names"] is None and v.get("dtype") != "string"

        passed = {k: v for d in dicts for k, v in d.items() if unnamed(v)}
        out = original(*({k: v for k, v in d.items() if k not in passed} for d in dicts))
        out.update(passed)
        return out

    return combine_feature_dicts


def _with_array_values(original):
    import functools

    @functools.wraps(original)
    def build_dataset_frame(ds_features, values, prefix):
        import numpy as np
        from lerobot.utils.constants import DEFAULT_FEATURES

        frame = original(ds_features, values, prefix)
        for key, ft in ds_features.items():
            if (key in frame or key in DEFAULT_FEATURES or not key.startswith(f"{prefix}.")
                    or ft.get("dtype") in ("image", "video", "string")):
                continue
            name = key.removeprefix(f"{prefix}.")
            if name in values:
                frame[key] = np.asarray(values[name])  # LeRobot's add_frame checks dtype and shape
            elif key in values:
                frame[key] = np.asarray(values[key])
        return frame

    return build_dataset_frame


def _without_undrawable_arrays(original):
    import functools

    from lerobot.utils.constants import OBS_STR

    @functools.wraps(original)
    def log_visualization_data(*args, observation=None, **kwargs):
        if observation and _NOT_DISPLAYED:
            observation = {k: v for k, v in observation.items()
                           if k not in _NOT_DISPLAYED and k.removeprefix(f"{OBS_STR}.") not in _NOT_DISPLAYED}
        return original(*args, observation=observation, **kwargs)

    return log_visualization_data


def _announcing_dataset(original):
    def video_encoding_manager(dataset, *args, **kwargs):
        for callback in list(_DATASET_LISTENERS.values()):
            callback(dataset)
        return original(dataset, *args, **kwargs)

    video_encoding_manager._dextac_original = original
    return video_encoding_manager
