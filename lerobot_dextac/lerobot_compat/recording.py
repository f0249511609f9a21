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
