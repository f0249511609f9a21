"""Faster action-chunk queries for LeRobot 0.6 datasets (a drop-in for one reader method).

LeRobot's ``DatasetReader._query_hf_dataset`` fetches the frames of a delta-timestamp window (an ACT
action chunk: 100 frames) with ``hf_dataset[key][indices]``. In ``datasets`` 4.x that ``Column`` lookup
formats whole rows, so every marker cloud (and, with ``--dataset.video=false``, every PNG image) of all
100 frames is decoded to read 100 action vectors: 0.35 s per chunk on a video dataset, 3.7 s of data
loading per batch of 8 (5x slower training end to end, ``lerobot-dextac-bench --storage=true``); with PNG,
0.83 s per chunk and 37 s per batch. Selecting the column first
(``hf_dataset.select_columns([key])[indices][key]``) returns the same tensors in about 1 ms.

:func:`lerobot_dextac.lerobot_compat.install_fast_chunk_queries` swaps it in once (idempotent), when a
``dextac_act`` policy with ``fast_chunk_queries`` (default on) is built, i.e. only in processes that train or
run that policy; a key it cannot serve goes to LeRobot's own method. The values are identical
(tests/datasets/test_delta_query.py compares both on a recorded dataset).
"""

from __future__ import annotations

import logging

import torch

logger = logging.getLogger(__name__)


def query_hf_dataset(self, query_indices: dict[str, list[int]]) -> dict:
    """Column first; a key this cannot serve goes to LeRobot's own method (its fallback path kept)."""
    result: dict = {}
    rest: dict = {}
    cache = self.__dict__.setdefault("_dextac_column_views", {})
    for key, q_idx in query_indices.items():
        if key in self._meta.video_keys:
            continue
        relative = (
            q_idx if self._absolute_to_relative_idx is None else [self._absolute_to_relative_idx[i] for i in q_idx]
        )
        try:
            view = cache.get(key)
            if view is None or view[0] is not self.hf_dataset:
                view = (self.hf_dataset, self.hf_dataset.select_columns([key]))
                cache[key] = view
            result[key] = torch.stack(view[1][relative][key])
        except (KeyError, TypeError, IndexError, ValueError):
            rest[key] = q_idx
    if rest:
        result.update(type(self)._query_hf_dataset_lerobot(self, rest))
    return result
