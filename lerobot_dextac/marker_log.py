"""The robot's marker-cloud log: every observation's three (415, 3) clouds, written beside the recording.

LeRobot 0.6.1's ``hw_to_dataset_features`` takes every tuple-shaped robot feature for a camera, so the
clouds cannot be observation features of ``gex_dextac``; ``lerobot-record`` would drop (or choke on) them.
Instead the robot appends, for every ``get_observation()``, one fixed-size row to a session file:

- ``state``: the observation's 20 values as float32, in ``STATE_KEYS`` order: exactly the
  ``observation.state`` LeRobot's ``build_dataset_frame`` will store for that frame;
- ``markers_mm``: (3, 415, 3) float32, sensor frame, NaN where a marker is lost (the dataset's validity
  mask is derived from the NaNs when the clouds are added).

``lerobot-dextac-add-markers --root=ROOT`` later finds each recorded episode in the logs (its frames are
consecutive observations, so a run of rows whose ``state`` equals the episode's ``observation.state``
exactly) and adds the clouds to the dataset with LeRobot's ``add_features``. A session is
``<stamp>-<pid>.markers`` (rows, appended and flushed each frame, so a killed process keeps everything it
observed) and ``<stamp>-<pid>.json`` (layout, robot, and the reference clouds P_i(0) / force gain /
press threshold of eqs. 1-4 at connect).
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import numpy as np

from lerobot_dextac.features import FINGERS, N_MARKERS, STATE_KEYS

FORMAT = "lerobot_dextac.marker_log/1"
ROW = np.dtype([("state", "<f4", (len(STATE_KEYS),)), ("markers_mm", "<f4", (len(FINGERS), N_MARKERS, 3))])


def log_root() -> Path:
    """``$HF_LEROBOT_HOME/marker_logs/gex_dextac``: where LeRobot keeps its other per-robot files."""
    from lerobot.utils.constants import HF_LEROBOT_HOME

    return Path(HF_LEROBOT_HOME) / "marker_logs" / "gex_dextac"


def default_log_dir(robot_id: str) -> Path:
    """``<log_root()>/<robot id>``."""
    return log_root() / robot_id


class MarkerLogWriter:
    """One session's log. ``append`` costs one 15 kB write per frame."""

    def __init__(self, log_dir: str | Path, header: dict):
        self.dir = Path(log_dir).expanduser()
        self.dir.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S", time.gmtime()) + f"{time.time() % 1:.6f}"[1:]
        self.rows_path = self.dir / f"{stamp}-{os.getpid()}.markers"
        tactile = header.get("tactile", {})
        meta = {**header, "format": FORMAT, "state_keys": list(STATE_KEYS), "fingers": list(FINGERS),
                "row_dtype": ROW.descr, "started_utc": stamp,
                "tactile": {**tactile, "reference_mm": {f: np.asarray(r, dtype=float).round(6).tolist()
                                                        for f, r in tactile.get("reference_mm", {}).items()}}}
        self.rows_path.with_suffix(".json").write_text(json.dumps(meta))
        self._fh = open(self.rows_path, "ab", buffering=0)  # unbuffered: each row reaches the OS at once
        self._row = np.zeros((), dtype=ROW)
        self.rows = 0

    def append(self, state: np.ndarray, clouds_mm: dict[str, np.ndarray]) -> None:
        row = self._row
        row["state"] = np.asarray(state, dtype=np.float32)
        for i, f in enumerate(FINGERS):
            row["markers_mm"][i] = clouds_mm[f]
        self._fh.write(row.tobytes())
        self.rows += 1

    def close(self) -> None:
        if not self._fh.closed:
            self._fh.close()


def read_session(rows_path: str | Path) -> tuple[dict, np.ndarray]:
    """(header, rows) of one session; rows is a read-only memmap of :data:`ROW` (a torn last row is ignored)."""
    rows_path = Path(rows_path)
    header = json.loads(rows_path.with_suffix(".json").read_text())
    if header.get("format") != FORMAT:
        raise ValueError(f"{rows_path.with_suffix('.json')}: format {header.get('format')!r}, expected {FORMAT!r}")
    if header.get("state_keys") != list(STATE_KEYS) or np.dtype([tuple(d) for d in header["row_dtype"]]) != ROW:
        raise ValueError(f"{rows_path}: written with another state layout or row format than this version reads")
    n = rows_path.stat().st_size // ROW.itemsize
    rows = np.memmap(rows_path, dtype=ROW, mode="r", shape=(n,)) if n else np.zeros(0, dtype=ROW)
    return header, rows


def find_sessions(log_dirs) -> list[Path]:
    """Every session (``*.markers`` with its header) under the given folders, oldest first."""
    found = set()
    for d in log_dirs:
        d = Path(d).expanduser()
        if d.is_dir():
            found.update(p for p in d.rglob("*.markers") if p.with_suffix(".json").is_file())
    return sorted(found, key=lambda p: (p.name, str(p)))
