"""A stage command forked from the preloaded server does what the same command does as a subprocess: its output
in the log, its exit code, its working folder; anything but a console script of this environment runs as a
subprocess."""

import os
import sys
from pathlib import Path

import pytest

from lerobot_dextac.experiments.launch import Launcher, _entry_point
from lerobot_dextac.experiments.stages import Stage, StageError

BIN = Path(sys.executable).parent


def _run(launch: str, cmd: list[str], log: Path, cwd: Path | None = None) -> int:
    with open(log, "a") as fh:
        return Launcher(launch).start(cmd, fh, cwd).wait()


@pytest.mark.timeout(300)
def test_forked_command_matches_the_subprocess(tmp_path):
    assert _entry_point(str(BIN / "lerobot-dextac-experiments")) == "lerobot_dextac.scripts.experiments:main"
    assert _entry_point("/usr/bin/env") is None and _entry_point(sys.executable) is None
    help_cmd = [str(BIN / "lerobot-dextac-experiments"), "--help"]
    bad_cmd = [str(BIN / "lerobot-dextac-experiments"), "--out=x", "--launch=threads"]
    texts = {}
    for launch in ("forkserver", "subprocess"):
        assert _run(launch, help_cmd, tmp_path / f"{launch}_help.txt") == 0
        texts[launch] = (tmp_path / f"{launch}_help.txt").read_text()
        assert _run(launch, bad_cmd, tmp_path / f"{launch}_bad.txt") == 1  # SystemExit("prog: message")
        bad = (tmp_path / f"{launch}_bad.txt").read_text()
        assert "unknown --launch='threads'; allowed: forkserver, subprocess" in bad, bad
    assert "--launch" in texts["forkserver"] and texts["forkserver"] == texts["subprocess"]
    # The working folder: a relative --out lands under cwd (a report of nothing finished).
    cmd = [str(BIN / "lerobot-dextac-experiments"), "--suite=zero_shot", "--out=rel", "--report_only=true"]
    assert _run("forkserver", cmd, tmp_path / "cwd.txt", cwd=tmp_path) == 0
    assert (tmp_path / "rel" / "report.md").is_file(), (tmp_path / "cwd.txt").read_text()
    # Not a console script: a subprocess under either launch.
    assert _run("forkserver", [sys.executable, "-c", "import sys; print('plain'); sys.exit(3)"],
                tmp_path / "plain.txt") == 3
    assert (tmp_path / "plain.txt").read_text() == "plain\n"
    assert os.getcwd() != str(tmp_path)  # the child's chdir stayed in the child


def test_a_failed_forked_command_fails_its_stage_naming_it(tmp_path):
    cmd = [str(BIN / "lerobot-dextac-experiments"), "--out=x", "--suite=tables"]
    st = Stage("s", {}, lambda d, s: None, lambda d: "", launcher=Launcher("forkserver"))
    with pytest.raises(StageError, match=r"(?s)stage s: command failed \(exit 1\).*unknown --suite='tables'"):
        st.sh(cmd, tmp_path / "log.txt")
    assert st.commands == [cmd]
    with pytest.raises(ValueError, match="unknown launch 'threads'; allowed: forkserver, subprocess"):
        Launcher("threads")


def test_without_a_forkserver_every_command_is_a_subprocess(monkeypatch):
    import multiprocessing

    monkeypatch.setattr(multiprocessing, "get_all_start_methods", lambda: ["spawn"])  # as on Windows
    assert Launcher("forkserver").launch == "subprocess"
