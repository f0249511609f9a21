"""Throughput of the tactile image path, for ``lerobot-dextac-bench``.

``run_stereo_bench``: the real sensor's full per-frame pipeline (detect + match + triangulate +
eqs. 1-4) on rendered 640x480 stereo pairs, one core. ``run_render_bench``: the simulator's
renderer. Both return plain dicts of numbers (ms)."""

from __future__ import annotations

import time

import numpy as np

from lerobot_dextac.features import DEFAULT_IMAGE_HW, PAPER_IMAGE_HW


def _one_core():
    import cv2

    previous = cv2.getNumThreads()
    cv2.setNumThreads(1)
    return cv2, previous


def run_stereo_bench(n_frames: int = 60, hw: tuple[int, int] = PAPER_IMAGE_HW, n_sensors: int = 3) -> dict:
    """Median and mean wall-clock ms (and median CPU ms) per sensor per frame for the full stereo
    pipeline at ``hw`` (default 640x480), with ``cv2.setNumThreads(1)``; the frames are a press sequence rendered by
    :func:`~lerobot_dextac.tactile.render.render_stereo` through known cameras (rendering is not
    timed). Also reports the worst marker error against the rendered truth (mm)."""
    from lerobot_dextac.tactile.biotip import dome_markers
    from lerobot_dextac.tactile.render import StereoRig, render_stereo
    from lerobot_dextac.tactile.stereo import BioTipTracker, StereoCalibration
    from lerobot_dextac.tactile.synthetic import press_cloud

    cv2, previous = _one_core()
    try:
        rig = StereoRig.default()
        ref = dome_markers()
        truths = [
            press_cloud(ref, (1.0, -0.5), 1.5 * k / n_frames, 2.5, (0.2 * k / n_frames, 0.0)) for k in range(n_frames)
        ]
        frames = [render_stereo(t, rig, hw) for t in truths]
        trackers = [
            BioTipTracker(StereoCalibration.from_rig(rig, hw, sensor_id=f"bench-{i}")) for i in range(n_sensors)
        ]
        for tr in trackers:
            tr.tare(*render_stereo(ref, rig, hw))
        per_frame_ms, per_frame_cpu_ms = [], []
        worst_mm = 0.0
        for truth, (left, right) in zip(truths, frames, strict=False):
            t0, c0 = time.perf_counter(), time.process_time()
            outs = [tr.process(left, right) for tr in trackers]
            per_frame_ms.append((time.perf_counter() - t0) * 1e3 / n_sensors)
            per_frame_cpu_ms.append((time.process_time() - c0) * 1e3 / n_sensors)
            worst_mm = max(worst_mm, float(np.nanmax(np.linalg.norm(outs[0].markers_mm - truth, axis=1))))
        per_frame_ms = np.asarray(per_frame_ms[1:])  # the first frame warms caches
        cpu_ms = np.asarray(per_frame_cpu_ms[1:])
        med = float(np.median(per_frame_ms))
        return {
            "resolution": f"{hw[1]}x{hw[0]}",
            "n_sensors": n_sensors,
            "n_frames": n_frames,
            "ms_per_sensor_median": med,
            "ms_per_sensor_mean": float(per_frame_ms.mean()),
            "ms_per_sensor_p95": float(np.percentile(per_frame_ms, 95)),
            # CPU time of this process: what the pipeline costs when the core is not shared.
            "cpu_ms_per_sensor_median": float(np.median(cpu_ms)),
            "hz_all_sensors_one_core": 1e3 / (med * n_sensors),
            "max_marker_error_mm": worst_mm,
        }
    finally:
        cv2.setNumThreads(previous)


def run_render_bench(n: int = 200) -> dict:
    """ms per rendered stereo pair at the policy resolution (96x128) and the paper's (480x640)."""
    from lerobot_dextac.tactile.biotip import dome_markers
    from lerobot_dextac.tactile.render import StereoRig, render_stereo
    from lerobot_dextac.tactile.synthetic import press_cloud

    cv2, previous = _one_core()
    try:
        rig = StereoRig.default()
        cloud = press_cloud(dome_markers(), depth_mm=1.0)
        out = {}
        for hw in (DEFAULT_IMAGE_HW, PAPER_IMAGE_HW):
            render_stereo(cloud, rig, hw)
            best, best_cpu = np.inf, np.inf
            reps = max(n // 5, 1)
            for _ in range(5):
                t0, c0 = time.perf_counter(), time.process_time()
                for _ in range(reps):
                    render_stereo(cloud, rig, hw)
                best = min(best, (time.perf_counter() - t0) * 1e3 / reps)
                best_cpu = min(best_cpu, (time.process_time() - c0) * 1e3 / reps)
            out[f"render_ms_per_pair_{hw[1]}x{hw[0]}"] = float(best)
            out[f"render_cpu_ms_per_pair_{hw[1]}x{hw[0]}"] = float(best_cpu)
        return out
    finally:
        cv2.setNumThreads(previous)


if __name__ == "__main__":
    print(run_stereo_bench())
    print(run_render_bench())
