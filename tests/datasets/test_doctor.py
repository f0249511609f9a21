"""The outside dataset checker ``lerobot-doctor`` (a test dependency) on freshly recorded demonstrations:
no outlier in ``action`` or ``observation.state``. Before the contact gate it flagged the index and middle
CoP x (one-frame CoP spikes at 0 N, tactile.biotip). What else it reports is explained in docs/recording.md."""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

pytestmark = pytest.mark.slow


def _doctor(root: Path) -> list[str]:
    exe = Path(sys.executable).with_name("lerobot-doctor")
    cmd = [str(exe) if exe.exists() else shutil.which("lerobot-doctor"), "check", str(root), "--json"]
    out = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    report = json.loads(out.stdout)
    return [m["message"] for check in report["checks"] for m in check["messages"] if m["severity"] != "PASS"]


def test_doctor_finds_no_outlier_in_state_or_action(tmp_path):
    from lerobot_dextac.recording.demos import record_size

    root = tmp_path / "dextac_30ml"
    # Full demonstrations from the open hand (contact comes and goes), seeds of the report range.
    summary = record_size(30, 4, root, "local/dextac_30ml", image_hw=(48, 64), seed=1000)
    assert summary["frames"] > 400
    warnings = _doctor(root)
    outliers = [
        w for w in warnings if "outlier" in w and w.split("[")[0].split(":")[0] in ("action", "observation.state")
    ]
    assert outliers == [], outliers
    # It still reads the dataset: it warns about the marker masks of markers nothing touches (documented).
    assert any("markers_valid" in w for w in warnings)
