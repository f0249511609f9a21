"""The column-first chunk query returns exactly what LeRobot's own query returns, much faster."""


import pytest
import torch


@pytest.fixture(scope="module")
def image_dataset(tmp_path_factory):
    from lerobot_dextac.scripts import demos

    root = tmp_path_factory.mktemp("dq")
    assert demos.main(["--sizes=[30]", "--dataset.num_episodes=1", f"--dataset.root={root / 'dextac_30ml'}",
                       "--image_hw=[48,64]", "--max_frames=60", "--dataset.video=false"]) == 0
    return root / "dextac_30ml"


def test_same_values_as_lerobots_query_from_the_column_alone(image_dataset):
    """The chunk query serves the action column alone (no whole rows formatted) and gives LeRobot's values;
    how much faster: lerobot-dextac-bench --storage=true."""
    from lerobot.datasets.dataset_reader import DatasetReader
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from lerobot_dextac.lerobot_compat import install_fast_chunk_queries

    fps = 30
    ds = LeRobotDataset("local/dextac_30ml", root=image_dataset,
                        delta_timestamps={"action": [i / fps for i in range(40)], "observation.state": [0.0]})
    reader_cls = DatasetReader
    original = getattr(reader_cls, "_query_hf_dataset_lerobot", reader_cls._query_hf_dataset)
    assert install_fast_chunk_queries() and install_fast_chunk_queries()  # idempotent
    reader = ds.reader if hasattr(ds, "reader") else next(v for v in vars(ds).values() if isinstance(v, reader_cls))
    query = {"action": list(range(5, 45)), "observation.state": [7]}
    theirs = original(reader, query)
    ours = reader._query_hf_dataset(query)
    for key in query:
        assert torch.equal(theirs[key], ours[key])
    views = reader.__dict__["_dextac_column_views"]  # the one-column views the fast path read from
    assert set(views) == set(query) and all(v[1].column_names == [k] for k, v in views.items())
    item = ds[10]
    assert item["action"].shape == (40, 20)
