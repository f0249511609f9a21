"""Reaches into LeRobot's eval loop and vector envs (the table of every reach: :mod:`lerobot_dextac.lerobot_compat`)."""

from __future__ import annotations

import logging
import sys
from pathlib import Path

logger = logging.getLogger(__name__)


def eval_output_dir() -> Path | None:
    """lerobot-eval's ``--output_dir``, read from the ``cfg`` of ``eval_main`` up the call stack (it calls
    ``make_env`` -> ``create_envs``). None outside lerobot-eval."""
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_code.co_name == "eval_main" and "lerobot_eval" in frame.f_code.co_filename:
            out = getattr(frame.f_locals.get("cfg"), "output_dir", None)
            return Path(out) if out else None
        frame = frame.f_back
    return None


def lazy_async_vector_env():
    """LeRobot's lazy forkserver async vector env class (private in 0.6.1)."""
    from lerobot.envs.utils import _LazyAsyncVectorEnv

    return _LazyAsyncVectorEnv
