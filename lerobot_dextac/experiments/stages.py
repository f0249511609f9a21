"""Resumable pipeline stages: each stage owns one folder and a ``stage.json`` saying what made it.

A stage is reused only when its ``stage.json`` says it finished, its configuration hash (which covers
the hashes of the stages it reads) equals the one asked for, and its outputs pass the stage's own check.
A stage that never finished, or whose outputs are missing or corrupt, is redone from scratch; one that
finished under another configuration is refused with a message naming it, so a rerun never mixes
results of two configurations.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from importlib import metadata
from pathlib import Path

from lerobot_dextac.experiments.launch import Launcher

STAGE_FILE = "stage.json"
STARTED_FILE = "started.json"  # written when a stage starts: which configuration the partial folder holds
COMMANDS_FILE = "commands.jsonl"  # each command as it starts, so a stage continued across runs records every part's


class StageError(RuntimeError):
    """A stage failed or cannot be reused; the message names the stage."""


def config_hash(config: dict) -> str:
    """Stable short hash of a JSON-able configuration."""
    return hashlib.sha256(json.dumps(config, sort_keys=True, default=str).encode()).hexdigest()[:16]


def versions() -> dict[str, str]:
    out = {"python": platform.python_version(), "platform": platform.platform(), "cpu": cpu_description(),
           "git_commit": _git_commit()}
    for dist in ("lerobot_robot_dextac", "lerobot", "torch", "mujoco", "pin", "numpy"):
        try:
            out[dist] = metadata.version(dist)
        except metadata.PackageNotFoundError:
            out[dist] = "not installed"
    return out


def cpu_description(cpuinfo: Path = Path("/proc/cpuinfo")) -> str:
    """The CPU a stage ran on, as its wall time needs it: model, cores, and the widest bf16/vector units (a
    training on an AVX2-only CPU takes about twice as long as on one with AMX or AVX-512 bf16, docs/policy.md)."""
    model, flags = platform.processor() or platform.machine(), set()
    try:
        for line in cpuinfo.read_text().splitlines():
            key, _, value = line.partition(":")
            if key.strip() == "model name" and value.strip():
                model = value.strip()
            elif key.strip() == "flags":
                flags = set(value.split())
    except OSError:  # not Linux: the model alone
        pass
    units = next((name for flag, name in (("amx_bf16", "AMX bf16"), ("avx512_bf16", "AVX-512 bf16"),
                                          ("avx512f", "AVX-512"), ("avx2", "AVX2")) if flag in flags), None)
    return f"{model}, {os.cpu_count()} cores" + (f", {units}" if units else "")


def _git_commit() -> str:
    """The checkout's commit (with '+dirty' for uncommitted changes), or 'unknown' outside a git checkout."""
    here = Path(__file__).resolve().parent
    try:
        sha = subprocess.run(["git", "rev-parse", "HEAD"], cwd=here, capture_output=True, text=True, timeout=10)
        if sha.returncode != 0:
            return "unknown"
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"], cwd=here,
                               capture_output=True, text=True, timeout=10).stdout.strip()
        return sha.stdout.strip() + ("+dirty" if dirty else "")
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def _read_commands(path: Path) -> list[list[str]]:
    """The commands a stage folder's earlier parts started (``COMMANDS_FILE``); [] when there is none."""
    if not path.is_file():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def _earlier_parts_wall_s(d: Path, started: dict) -> float:
    """Wall time, s, of the earlier parts of a stage that is continued (``started``: its parsed
    ``started.json``): each part ran from its ``started.json`` write to the last write in the folder
    (a stopped part records nothing else)."""
    t0 = (d / STARTED_FILE).stat().st_mtime
    last = max((f.stat().st_mtime for f in d.rglob("*") if f.is_file()), default=t0)
    return round(float(started.get("earlier_wall_s", 0.0)) + max(0.0, last - t0), 1)


@dataclass
class Stage:
    """One unit of work: ``run(stage_dir)`` makes the outputs, ``check(stage_dir)`` returns what is wrong
    with them ("" when fine). ``commands`` are the exact command lines it runs (recorded)."""

    name: str
    config: dict
    run: Callable[[Path, Stage], None]
    check: Callable[[Path], str]
    cost_s: float = 1.0  # estimated wall time, s (the ETA rescales it by what the finished stages took)
    commands: list[list[str]] = field(default_factory=list)
    seeds: list[int] = field(default_factory=list)
    # True: a run that stopped part way (same configuration) keeps its folder and ``run`` continues it
    # (a training resumes from its last checkpoint); False: the folder is wiped and the stage redone.
    resumable: bool = False
    # How the commands start (the Runner sets its own): see :mod:`.launch`.
    launcher: Launcher = field(default_factory=lambda: Launcher("subprocess"), repr=False)
    # Where each command is also written as it starts (the Runner sets it to the stage folder's COMMANDS_FILE).
    commands_file: Path | None = field(default=None, repr=False)

    @property
    def hash(self) -> str:
        return config_hash({"name": self.name, **self.config})

    def record_command(self, cmd: list[str]) -> None:
        """Keep ``cmd`` in ``commands``, and on disk before it starts: a part stopped by a signal writes no record."""
        self.commands.append(cmd)
        if self.commands_file is not None:
            with open(self.commands_file, "a") as fh:
                fh.write(json.dumps(cmd) + "\n")

    def sh(self, cmd: list[str], log: Path, cwd: Path | None = None) -> None:
        """Run one command, its output appended to ``log``; a non-zero exit fails the stage."""
        self.record_command(cmd)
        with open(log, "a") as fh:
            fh.write(f"$ {' '.join(cmd)}\n")
            fh.flush()
            rc = self.launcher.start(cmd, fh, cwd).wait()
        if rc != 0:
            tail = log.read_text(errors="replace").splitlines()[-15:]
            raise StageError(f"stage {self.name}: command failed (exit {rc}): {' '.join(cmd)}\n  "
                             + "\n  ".join(tail) + f"\n(full log: {log})")

    def sh_side_by_side(self, cmds: list[list[str]], logs: list[Path]) -> None:
        """Run the commands at once (one process each, output to its own log) and wait for all; any
        non-zero exit fails the stage, naming the command."""
        for cmd in cmds:
            self.record_command(cmd)
        procs = []
        for cmd, log in zip(cmds, logs, strict=True):
            fh = open(log, "a")
            fh.write(f"$ {' '.join(cmd)}\n")
            fh.flush()
            procs.append((cmd, log, fh, self.launcher.start(cmd, fh)))
        failed = []
        for cmd, log, fh, proc in procs:
            rc = proc.wait()
            fh.close()
            if rc != 0:
                failed.append(f"exit {rc}: {' '.join(cmd)} (log: {log})")
        if failed:
            raise StageError(
                f"stage {self.name}: {len(failed)} of {len(cmds)} commands failed:\n  " + "\n  ".join(failed)
            )


def read_record(stage_dir: Path) -> dict | None:
    try:
        return json.loads((stage_dir / STAGE_FILE).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None


class Runner:
    """Runs stages in order under ``out_dir``, reusing finished ones, printing progress with an ETA."""

    def __init__(self, out_dir: Path, stages: list[Stage], log: Callable[[str], None] = print,
                 launch: str = "forkserver"):
        self.out_dir = Path(out_dir)
        self.stages = stages
        self.log = log
        self.launcher = Launcher(launch)  # how every stage's commands start (not in any hash: same outputs)
        # actual / estimated wall time of the finished stages, this run's and reused ones', per kind of stage
        # (demos, train, eval, ...): a demonstration's estimate says nothing about a training's.
        self._took: dict[str, list[float]] = {}

    @staticmethod
    def _kind(stage: Stage) -> str:  # demos, dataset, train, eval, robust: the name's first word
        return stage.name.split("_")[0]

    def _count_took(self, stage: Stage, wall_s: float) -> None:
        kind = self._took.setdefault(self._kind(stage), [0.0, 0.0])
        kind[0] += wall_s
        kind[1] += stage.cost_s

    def _scale(self, stage: Stage) -> float:
        took = self._took.get(self._kind(stage))
        return 1.0 if not took else took[0] / max(took[1], 1e-9)

    def _eta_s(self, stages: list[Stage]) -> float:
        return sum(self._scale(s) * s.cost_s for s in stages)

    def status(self, stage: Stage) -> str:
        """'reuse', 'run' (never finished, or outputs bad: redo) or raises on a changed configuration."""
        d = self.out_dir / stage.name
        rec = read_record(d)
        if rec is None or rec.get("status") != "done":
            return "run"
        if rec.get("config_hash") != stage.hash:
            raise StageError(
                f"stage {stage.name}: {d} was made with another configuration (hash {rec.get('config_hash')}, "
                f"now {stage.hash}); use a new --out, or delete {d} (and the stages after it) to redo it"
            )
        problem = stage.check(d)
        if problem:
            self.log(f"[{stage.name}] finished before, but its outputs are bad ({problem}): redoing it")
            return "run"
        return "reuse"

    def _continues(self, stage: Stage, d: Path) -> dict | None:
        """The parsed ``started.json`` of a resumable stage's partial folder of the same configuration,
        kept for ``run`` to continue; None when the folder is to be started clean."""
        if not d.exists() or not stage.resumable or read_record(d) is not None:
            return None  # a finished record with bad outputs is redone from scratch
        try:
            started = json.loads((d / STARTED_FILE).read_text())
        except (FileNotFoundError, json.JSONDecodeError):
            return None
        if started.get("config_hash") == stage.hash:
            self.log(f"[{stage.name}] continuing the run that stopped part way")
            return started
        return None

    def run(self) -> dict[str, dict]:
        self.out_dir.mkdir(parents=True, exist_ok=True)
        plan = [(s, self.status(s)) for s in self.stages]  # refuse changed configurations before any work
        left = [s for s, st in plan if st == "run"]
        records = {}
        for k, (stage, state) in enumerate(plan, 1):
            d = self.out_dir / stage.name
            head = f"[{k}/{len(plan)} {stage.name}]"
            if state == "reuse":
                self.log(f"{head} reused (configuration {stage.hash} matches)")
                records[stage.name] = rec = read_record(d)
                if isinstance(rec.get("wall_s"), (int, float)):  # an earlier run's time scales this one's ETA
                    self._count_took(stage, float(rec["wall_s"]))
                continue
            self.log(
                f"{head} running (this stage ~{self._scale(stage) * stage.cost_s / 60:.1f} min, "
                f"ETA {self._eta_s(left) / 60:.1f} min for all that is left)"
            )
            earlier = self._continues(stage, d)
            started = time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime())
            if earlier is not None:
                earlier_s = _earlier_parts_wall_s(d, earlier)
                first_started = earlier.get("first_started")  # absent in folders from before it was kept
            else:
                earlier_s, first_started = 0.0, started
                if d.exists():
                    shutil.rmtree(d)  # never finished or bad outputs: start clean
            d.mkdir(parents=True, exist_ok=True)
            (d / STARTED_FILE).write_text(json.dumps(
                {"config_hash": stage.hash, "earlier_wall_s": earlier_s, "first_started": first_started}))
            t0 = time.perf_counter()
            stage.commands_file = d / COMMANDS_FILE
            stage.commands[:] = _read_commands(stage.commands_file)  # the earlier parts' (none: a clean folder)
            stage.launcher = self.launcher
            try:
                stage.run(d, stage)
            except StageError:
                raise
            except Exception as err:  # noqa: BLE001 - name the stage, keep the cause
                raise StageError(f"stage {stage.name} failed: {type(err).__name__}: {err}") from err
            problem = stage.check(d)
            if problem:
                raise StageError(f"stage {stage.name} ran but its outputs are bad: {problem}")
            wall = time.perf_counter() - t0
            rec = {
                "stage": stage.name,
                "status": "done",
                "config_hash": stage.hash,
                "config": stage.config,
                "commands": stage.commands,
                "seeds": stage.seeds,
                "versions": versions(),
                "started": started,  # this (last) part's start
                "first_started": first_started,  # the first part's start (None: not kept then)
                "wall_s": round(earlier_s + wall, 1),  # every part of a stage continued across runs
                "wall_s_earlier_parts": earlier_s,
                "launch": self.launcher.launch,
                "argv": sys.argv,
            }
            tmp = d / (STAGE_FILE + ".tmp")
            tmp.write_text(json.dumps(rec, indent=1, default=str))
            tmp.replace(d / STAGE_FILE)  # atomic: a killed run leaves no "done" record
            records[stage.name] = rec
            self._count_took(stage, earlier_s + wall)
            left.remove(stage)
            self.log(f"{head} done in {wall:.0f} s" + (f" ({earlier_s + wall:.0f} s with its earlier parts)"
                                                         if earlier is not None else ""))
        return records
