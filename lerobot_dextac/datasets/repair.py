"""Make a dataset whose recording was killed loadable again, keeping every completed episode.

Two recorders write DexTac datasets, and a kill (``kill -9``, power cut) leaves each in its own state:

- ``lerobot-dextac-demos`` closes the dataset's files after every saved episode (LeRobot's
  ``finalize``) and reopens it (``LeRobotDataset.resume``). Killed while an episode was recorded, the
  dataset loads as it is; killed inside the few milliseconds of saving one, that episode can be half
  written.
- Stock ``lerobot-record`` keeps one data-parquet writer and one episode-metadata writer open for the
  whole session and buffers the metadata of up to 10 episodes in memory. Killed, the session's data
  file has no footer and its episodes have no ``meta/episodes`` rows, although their frames (and their
  videos, which are complete files after every save) are on disk.

:func:`repair_dataset` then

1. reads the complete row groups (one per saved episode) of every data file without a footer
   (:mod:`lerobot_dextac.datasets.parquet_salvage`) and writes them back as a complete file;
2. keeps the episodes whose metadata row and data rows are both on disk, from episode 0 on;
3. rebuilds the metadata of the episodes after those whose frames are complete on disk (and, for
   video features, inside the video files) but whose row never reached ``meta/episodes``: length,
   tasks, data and video positions, and per-episode stats by LeRobot's ``compute_episode_stats``
   (video stats from the decoded frames, the recorder took them from the frames before encoding),
   written through LeRobot's ``LeRobotDatasetMetadata.save_episode``. For a demos dataset, only
   episodes its sidecar log records;
4. drops the unfinished episode (always the last), rewrites ``info.json`` and ``stats.json``
   (LeRobot's ``aggregate_stats`` over the kept episodes' own stats) and the sidecar log.

Every file it replaces or drops goes into ``<root>/.repair/`` first (nothing is deleted). Then
``LeRobotDataset`` opens it and ``lerobot-record --resume=true`` or ``lerobot-dextac-demos --resume=true``
continues it. Repairing a repaired dataset changes nothing.
"""

from __future__ import annotations

import json
import shutil
import tempfile
from pathlib import Path

REPAIR_DIR = ".repair"
INDEX_COLUMNS = ("episode_index", "frame_index", "index", "task_index")  # LeRobot's bookkeeping columns


def _readable(path: Path) -> bool:
    import pyarrow.parquet as pq

    try:
        pq.read_metadata(path)
        return True
    except Exception:  # noqa: BLE001 - any unreadable footer means the same here
        return False


def _episode_stats(row: dict) -> dict:
    """{feature: {stat: array}} from one ``meta/episodes`` row's ``stats/<feature>/<stat>`` columns."""
    import numpy as np

    stats: dict[str, dict] = {}
    for key, value in row.items():
        if key.startswith("stats/"):
            _, feature, stat = key.split("/", 2)
            stats.setdefault(feature, {})[stat] = np.asarray(value)
    return stats


def _file_indices(path: Path) -> tuple[int, int]:
    """(chunk, file) of ``.../chunk-CCC/file-FFF.ext``."""
    return int(path.parent.name.split("-")[1]), int(path.stem.split("-")[1])


class _Repair:
    def __init__(self, root: Path):
        from lerobot.datasets.io_utils import load_info

        self.root = root
        self.info = load_info(root)
        self.moved: list[str] = []
        self.salvaged: list[str] = []

    def move_aside(self, path: Path, copy: bool = False) -> None:
        dest = self.root / REPAIR_DIR / path.relative_to(self.root)
        for i in range(1, 1000):  # an earlier version of the same file is already there: keep both
            if not dest.exists():
                break
            dest = dest.with_name(f"{path.name}.{i}")
        dest.parent.mkdir(parents=True, exist_ok=True)
        (shutil.copy2 if copy else shutil.move)(str(path), dest)
        self.moved.append(str(path.relative_to(self.root)) + (" (copy; finished rows kept)" if copy else ""))

    # ------------------------------------------------------------------ data files
    def salvage_data_files(self) -> None:
        """Footerless data files: their complete row groups become a complete file."""
        import pyarrow.parquet as pq

        from lerobot_dextac.datasets.parquet_salvage import SalvageError, lerobot_data_schema, salvage_row_groups

        schema = None
        for path in sorted((self.root / "data").rglob("*.parquet")) if (self.root / "data").is_dir() else []:
            if _readable(path):
                continue
            schema = schema or lerobot_data_schema(self.info.features)
            try:
                table, groups = salvage_row_groups(path, schema)
            except SalvageError:
                table, groups = None, 0
            self.move_aside(path)
            if table is not None:
                pq.write_table(table, path, compression="snappy", use_dictionary=True)
                self.salvaged.append(f"{path.relative_to(self.root)}: {groups} complete row group(s), "
                                     f"{table.num_rows} frames")

    def data_by_episode(self) -> dict[int, tuple[Path, object]]:
        """episode -> (data file, its rows' INDEX_COLUMNS as an arrow table), for every readable data file.
        Only the bookkeeping columns: the frames themselves (images in a PNG dataset) are read only for
        the episodes whose metadata is rebuilt."""
        import pyarrow.compute as pc
        import pyarrow.parquet as pq

        out = {}
        for path in sorted((self.root / "data").rglob("*.parquet")) if (self.root / "data").is_dir() else []:
            table = pq.read_table(path, columns=list(INDEX_COLUMNS))
            for ep in pc.unique(table.column("episode_index")).to_pylist():
                out[int(ep)] = (path, table.filter(pc.equal(table.column("episode_index"), ep)))
        return out

    # ------------------------------------------------------------------ rebuilt metadata
    def video_files(self, key: str) -> list[tuple[int, int, float]]:
        """(chunk, file, duration s) of every video file of ``key``, in order."""
        from lerobot.datasets.video_utils import get_video_duration_in_s

        folder = self.root / "videos" / key
        files = sorted(folder.rglob("file-*.mp4"), key=_file_indices) if folder.is_dir() else []
        out = []
        for f in files:
            try:
                out.append((*_file_indices(f), float(get_video_duration_in_s(f))))
            except Exception:  # noqa: BLE001 - an unreadable video holds nothing we can use
                break
        return out

    def place_in_videos(self, kept_last: dict | None, lengths: list[int]) -> list[dict]:
        """Per rebuilt episode, its ``videos/<key>/...`` metadata; stops at the first episode that
        some video file does not hold in full (its encoding never finished)."""
        fps = float(self.info.fps)
        tol = 0.5 / fps
        placed: list[dict] = [{} for _ in lengths]
        count = len(lengths)
        for key in (k for k, ft in self.info.features.items() if ft["dtype"] == "video"):
            files = self.video_files(key)
            if kept_last is not None:
                where = (kept_last[f"videos/{key}/chunk_index"], kept_last[f"videos/{key}/file_index"])
                start = float(kept_last[f"videos/{key}/to_timestamp"])
                i = next((j for j, f in enumerate(files) if f[:2] == where), len(files))
            else:
                i, start = 0, 0.0
            for e, n in enumerate(lengths[:count]):
                duration = n / fps
                while i < len(files) and start + duration > files[i][2] + tol and abs(start - files[i][2]) <= tol:
                    i, start = i + 1, 0.0  # this file is full: the episode went into the next one
                if i >= len(files) or start + duration > files[i][2] + tol:
                    count = e
                    break
                placed[e].update({f"videos/{key}/chunk_index": files[i][0], f"videos/{key}/file_index": files[i][1],
                                  f"videos/{key}/from_timestamp": start,
                                  f"videos/{key}/to_timestamp": start + duration})
                start += duration
        return placed[:count]

    def rebuilt_stats(self, table, videos: dict, tmp: Path) -> dict:
        """LeRobot's ``compute_episode_stats`` of one episode from what is on disk."""
        import io

        import numpy as np
        from lerobot.datasets.compute_stats import compute_episode_stats, sample_indices
        from lerobot.datasets.video_utils import decode_video_frames
        from PIL import Image

        n = table.num_rows
        data: dict = {}
        for key, ft in self.info.features.items():
            if ft["dtype"] in ("string", "language"):
                continue
            if ft["dtype"] in ("image", "video"):
                paths: list = [None] * n  # compute_episode_stats reads only the sampled frames
                picks = sample_indices(n)
                if ft["dtype"] == "image":
                    column = table.column(key).to_pylist()
                    images = [Image.open(io.BytesIO(column[i]["bytes"])) for i in picks]
                else:
                    path = self.root / self.info.video_path.format(
                        video_key=key, chunk_index=videos[f"videos/{key}/chunk_index"],
                        file_index=videos[f"videos/{key}/file_index"])
                    frames = table.column("frame_index").to_pylist()
                    ts = [videos[f"videos/{key}/from_timestamp"] + frames[i] / self.info.fps for i in picks]
                    decoded = decode_video_frames(path, ts, tolerance_s=1e-4, return_uint8=True)
                    images = [Image.fromarray(f.permute(1, 2, 0).numpy()) for f in decoded]
                for i, img in zip(picks, images, strict=True):
                    paths[i] = str(tmp / f"{key}-{i}.png")  # LeRobot's loader wants a str
                    img.save(paths[i])
                data[key] = paths
            else:
                values = np.asarray(table.column(key).to_pylist(), dtype=np.dtype(ft["dtype"]))
                data[key] = values.reshape(n) if tuple(ft["shape"]) == (1,) else values.reshape(n, *ft["shape"])
        return compute_episode_stats(data, self.info.features)

    def rebuild(self, first: int, kept_last: dict | None, on_disk: dict, logged: set[int] | None) -> int:
        """Metadata rows for episodes first, first+1, ... whose frames are complete on disk; returns how
        many were written."""
        import numpy as np
        import pyarrow.compute as pc
        import pyarrow.parquet as pq
        from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
        from lerobot.datasets.io_utils import load_tasks

        episodes = []
        e = first
        next_index = int(kept_last["dataset_to_index"]) if kept_last is not None else 0
        while e in on_disk and (logged is None or e in logged):
            path, table = on_disk[e]
            frames = np.asarray(table.column("frame_index").to_pylist()).ravel()
            index = np.asarray(table.column("index").to_pylist()).ravel()
            if not (np.array_equal(frames, np.arange(len(frames)))
                    and np.array_equal(index, np.arange(next_index, next_index + len(frames)))):
                break  # not one whole episode in recording order
            episodes.append((e, path, table))
            next_index += len(frames)
            e += 1
        placed = self.place_in_videos(kept_last, [t.num_rows for _, _, t in episodes])  # [{}] * n without videos
        episodes = episodes[: len(placed)]
        if not episodes:
            return 0
        tasks = load_tasks(self.root)
        task_of = {int(i): t for t, i in zip(tasks.index, tasks["task_index"], strict=True)}
        meta = LeRobotDatasetMetadata("local/repair", root=self.root)
        full: dict[Path, object] = {}  # each data file read whole once, only for the episodes rebuilt here
        with tempfile.TemporaryDirectory() as tmp:
            for (ep, path, _), videos in zip(episodes, placed, strict=True):
                if path not in full:
                    full[path] = pq.read_table(path)
                table = full[path].filter(pc.equal(full[path].column("episode_index"), ep))
                chunk, file = _file_indices(path)
                index = table.column("index").to_pylist()
                first_index = int(np.ravel(index[0])[0])
                ep_tasks = sorted({task_of[int(np.ravel(t)[0])] for t in table.column("task_index").to_pylist()})
                metadata = {"data/chunk_index": chunk, "data/file_index": file,
                            "dataset_from_index": first_index, "dataset_to_index": first_index + table.num_rows,
                            **videos}
                meta.save_episode(ep, table.num_rows, ep_tasks, self.rebuilt_stats(table, videos, Path(tmp)), metadata)
        meta.finalize()
        return len(episodes)


def repair_dataset(root: str | Path) -> dict:
    """Repair ``root`` in place; returns what was kept, rebuilt and moved aside. Idempotent."""
    from lerobot.datasets.io_utils import load_info

    from lerobot_dextac.datasets.schema import EPISODES_META

    root = Path(root)
    if not (root / "meta" / "info.json").is_file():
        raise FileNotFoundError(f"{root} has no meta/info.json: not a LeRobot dataset (nothing to repair)")
    job = _Repair(root)
    before = job.info.total_episodes
    job.salvage_data_files()
    rows = _metadata_rows(job)
    on_disk = job.data_by_episode()
    kept = _whole_episodes(job, rows, on_disk)
    n = len(kept)
    log = root / EPISODES_META
    log_lines = [ln for ln in log.read_text().splitlines() if ln.strip()] if log.is_file() else None
    logged = None if log_lines is None else {json.loads(ln)["episode_index"] for ln in log_lines}
    _keep_metadata_of(job, kept)
    rebuilt = job.rebuild(n, kept[-1] if kept else None, on_disk, logged)
    total = n + rebuilt
    dropped = sorted(({r["episode_index"] for r in rows} | set(on_disk) | set(range(before))) - set(range(total)))
    _keep_data_of(job, on_disk, total)
    dropped = sorted(set(dropped) | set(_set_aside_unfinished_images(job, total)))
    if log_lines is not None:
        log.write_text("".join(ln + "\n" for ln in log_lines if json.loads(ln)["episode_index"] < total))
    info = load_info(root)
    return {
        "root": str(root),
        "episodes": total,
        "frames": info.total_frames,
        "info_said": before,
        "rebuilt_episodes": list(range(n, total)),
        "salvaged": job.salvaged,
        "dropped_episodes": dropped,
        "moved_aside": job.moved,
    }


def _metadata_rows(job: _Repair) -> list[dict]:
    """The episode metadata rows that can be read, by episode index; unreadable files go aside (their rows are
    rebuilt from the data)."""
    import pyarrow.parquet as pq

    episodes_dir = job.root / "meta" / "episodes"
    for path in sorted(episodes_dir.rglob("*.parquet")) if episodes_dir.is_dir() else []:
        if not _readable(path):
            job.move_aside(path)
    rows = []
    for path in sorted(episodes_dir.rglob("*.parquet")):
        rows += pq.read_table(path).to_pylist()
    return sorted(rows, key=lambda r: r["episode_index"])


def _whole_episodes(job: _Repair, rows: list[dict], on_disk: dict) -> list[dict]:
    """The metadata rows, from the first, of episodes whose data is whole on disk where the row says."""
    kept = []
    for want, row in enumerate(rows):
        data_file = job.root / job.info.data_path.format(
            chunk_index=row["data/chunk_index"], file_index=row["data/file_index"]
        )
        have = on_disk.get(want)
        if row["episode_index"] != want or have is None or have[0] != data_file or have[1].num_rows != row["length"]:
            break  # the first episode not fully on disk: it and everything after it are unfinished
        kept.append(row)
    return kept


def _keep_metadata_of(job: _Repair, kept: list[dict]) -> None:
    """Metadata rows beyond the kept ones belong to episodes that are not whole on disk: set them aside before
    the rebuild appends rows for the episodes that are; info and stats then say the kept episodes."""
    import pyarrow.parquet as pq
    from lerobot.datasets.compute_stats import aggregate_stats
    from lerobot.datasets.io_utils import write_info, write_stats

    n = len(kept)
    for path in sorted((job.root / "meta" / "episodes").rglob("*.parquet")):
        table = pq.read_table(path)
        eps = table.column("episode_index").to_pylist()
        if eps and min(eps) >= n:
            job.move_aside(path)
        elif max(eps, default=-1) >= n:
            job.move_aside(path, copy=True)
            pq.write_table(table.take([i for i, e in enumerate(eps) if e < n]), path)
    job.info.total_episodes = n
    job.info.total_frames = int(sum(r["length"] for r in kept))
    job.info.splits = {"train": f"0:{n}"}
    write_info(job.info, job.root)
    if kept:
        write_stats(aggregate_stats([_episode_stats(r) for r in kept]), job.root)
    elif (job.root / "meta" / "stats.json").is_file():
        job.move_aside(job.root / "meta" / "stats.json")


def _keep_data_of(job: _Repair, on_disk: dict, total: int) -> None:
    """Data rows of episodes not kept: files holding only those go aside; a file mixing them with kept episodes
    keeps the kept rows (the whole file is copied aside first)."""
    import pyarrow.compute as pc
    import pyarrow.parquet as pq

    episodes_in: dict[Path, list[int]] = {}
    for ep, (path, _) in on_disk.items():
        episodes_in.setdefault(path, []).append(ep)
    for path, eps in sorted(episodes_in.items()):
        if min(eps) >= total:
            job.move_aside(path)
        elif max(eps) >= total:
            table = pq.read_table(path)
            job.move_aside(path, copy=True)
            pq.write_table(
                table.filter(pc.less(table.column("episode_index"), total)),
                path,
                compression="snappy",
                use_dictionary=True,
            )


def _set_aside_unfinished_images(job: _Repair, total: int) -> list[int]:
    """Frames an unfinished episode left for the image writer / video encoder go aside; returns their episodes."""
    images = job.root / "images"
    dropped = []
    for folder in sorted(images.glob("*/episode-*")) if images.is_dir() else []:
        if int(folder.name.split("-")[1]) >= total:
            dropped.append(int(folder.name.split("-")[1]))
            job.move_aside(folder)
    return dropped
