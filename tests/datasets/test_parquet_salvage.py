"""A parquet file cut off anywhere gives back exactly its complete row groups."""

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from lerobot_dextac.datasets.parquet_salvage import SalvageError, lerobot_data_schema, salvage_row_groups

FEATURES = {
    "action": {"dtype": "float32", "shape": (4,), "names": None},
    "observation.images.cam": {"dtype": "image", "shape": (8, 8, 3), "names": ["height", "width", "channels"]},
    "observation.tactile.markers_mm": {"dtype": "float32", "shape": (5, 3), "names": None},
    "observation.tactile.markers_valid": {"dtype": "uint8", "shape": (5,), "names": None},
    "timestamp": {"dtype": "float32", "shape": (1,), "names": None},
    "frame_index": {"dtype": "int64", "shape": (1,), "names": None},
    "episode_index": {"dtype": "int64", "shape": (1,), "names": None},
    "index": {"dtype": "int64", "shape": (1,), "names": None},
    "task_index": {"dtype": "int64", "shape": (1,), "names": None},
}


def _episode(schema, ep: int, n: int, first: int) -> pa.Table:
    rng = np.random.default_rng(ep)
    cols = {
        "action": rng.normal(size=(n, 4)).astype(np.float32).tolist(),
        "observation.images.cam": [{"bytes": rng.bytes(40), "path": None} for _ in range(n)],
        "observation.tactile.markers_mm": rng.normal(size=(n, 5, 3)).astype(np.float32).tolist(),
        "observation.tactile.markers_valid": rng.integers(0, 2, size=(n, 5)).astype(np.uint8).tolist(),
        "timestamp": (np.arange(n) / 30).astype(np.float32).tolist(),
        "frame_index": list(range(n)),
        "episode_index": [ep] * n,
        "index": list(range(first, first + n)),
        "task_index": [0] * n,
    }
    return pa.table(cols, schema=schema)


@pytest.fixture(scope="module")
def written(tmp_path_factory):
    """A file as LeRobot's writer leaves it: one row group per episode, footer at close."""
    schema = lerobot_data_schema(FEATURES)
    path = tmp_path_factory.mktemp("salvage") / "file-000.parquet"
    episodes, first = [], 0
    with pq.ParquetWriter(path, schema=schema, compression="snappy", use_dictionary=True) as writer:
        for ep, n in enumerate([7, 3, 11]):
            table = _episode(schema, ep, n, first)
            writer.write_table(table)
            episodes.append(table)
            first += n
    return schema, path, episodes


def test_every_cut_keeps_exactly_the_complete_row_groups(written, tmp_path):
    schema, path, episodes = written
    data = path.read_bytes()
    footer_len = int.from_bytes(data[-8:-4], "little")
    body = data[: len(data) - footer_len - 8]  # what a killed writer leaves: no footer
    meta = pq.read_metadata(path)
    group_ends = []
    for g in range(meta.num_row_groups):
        last = meta.row_group(g).column(meta.num_columns - 1)
        group_ends.append((last.dictionary_page_offset or last.data_page_offset) + last.total_compressed_size)
    assert group_ends[-1] == len(body)
    cut_path = tmp_path / "cut.parquet"
    rng = np.random.default_rng(0)
    cuts = sorted({*group_ends, *(e - 1 for e in group_ends), *(e + 1 for e in group_ends[:-1]),
                   *rng.integers(5, len(body), size=60).tolist()})
    for cut in cuts:
        cut_path.write_bytes(body[:cut])
        table, groups = salvage_row_groups(cut_path, schema)
        complete = sum(end <= cut for end in group_ends)
        assert groups == complete, cut
        if complete == 0:
            assert table is None
            continue
        expected = pa.concat_tables(episodes[:complete])
        assert table.schema.equals(schema), cut
        assert table.equals(expected), cut


def test_refuses_a_file_that_is_not_parquet(tmp_path):
    bad = tmp_path / "x.parquet"
    bad.write_bytes(b"not parquet at all")
    with pytest.raises(SalvageError, match="magic"):
        salvage_row_groups(bad, lerobot_data_schema(FEATURES))
