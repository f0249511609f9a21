"""How a stage starts its commands: each console script as a fresh subprocess, or forked from a server process
that has imported LeRobot, torch and the plugin once (``--launch=forkserver``, the default).

A LeRobot console script spends about 5.5 s of CPU importing LeRobot before it does anything (``lerobot-eval
--help``: 5.4 s user on a 2-core AMD EPYC), most of a smoke-scale stage. The forked child runs the entry point the
console script names (its ``console_scripts`` entry in the installed metadata) with the command's argv,
environment, working folder and output file, so it does what the command does. The server (Python's
multiprocessing forkserver, with these modules preloaded) only imports: it runs no torch operation and opens no
renderer, so a child inherits no thread pool or GL context, the hazards of forking. Anything that is not a
console script of this environment (and every command under ``--launch=subprocess``) runs as a subprocess.
"""

from __future__ import annotations

import atexit
import logging
import multiprocessing
import os
import subprocess
import sys
from importlib import import_module, metadata
from pathlib import Path
from typing import IO

LAUNCHES = ("forkserver", "subprocess")
# What the server imports once: the two LeRobot scripts every suite runs, and the plugin (with its demos tool).
PRELOAD = ["lerobot.scripts.lerobot_eval", "lerobot.scripts.lerobot_train", "lerobot_dextac",
           "lerobot_dextac.scripts.demos"]


def check_launch(launch: str) -> str:
    if launch not in LAUNCHES:
        raise ValueError(f"unknown launch {launch!r}; allowed: {', '.join(LAUNCHES)}")
    return launch


def _entry_point(script: str) -> str | None:
    """``module:function`` of a console script of this environment (the one running this code), else None."""
    path = Path(script)
    if path.parent != Path(sys.executable).parent:
        return None
    for ep in metadata.entry_points(group="console_scripts", name=path.name):
        return ep.value
    return None


def _run_entry_point(target: str, argv: list[str], log_path: str, cwd: str | None, env: dict[str, str]) -> None:
    """In the forked child: the command's output file, environment, folder and argv, then its entry point and the
    exit handlers an interpreter runs; its SystemExit (or exception) sets the child's exit code as it would the
    command's (multiprocessing's bootstrap turns it into the exit status and runs its own finalizers)."""
    fd = os.open(log_path, os.O_WRONLY | os.O_APPEND)
    os.dup2(fd, 1)
    os.dup2(fd, 2)
    os.close(fd)
    os.environ.clear()
    os.environ.update(env)
    if cwd is not None:
        os.chdir(cwd)
    sys.argv = argv
    module, _, func = target.partition(":")
    try:
        result = getattr(import_module(module), func)()
        code = result if isinstance(result, int) else 0
    except SystemExit as err:
        code = err.code
    finally:
        atexit._run_exitfuncs()  # noqa: SLF001 - what interpreter exit runs; multiprocessing's children skip it
        sys.stdout.flush()
        sys.stderr.flush()
    raise SystemExit(code)


class Started:
    """A command that is running; ``wait()`` gives its exit code."""

    def __init__(self, proc):
        self._proc = proc

    def wait(self) -> int:
        if isinstance(self._proc, subprocess.Popen):
            return self._proc.wait()
        self._proc.join()
        return self._proc.exitcode


class Launcher:
    """Starts commands as ``launch`` says (see the module's docstring)."""

    def __init__(self, launch: str = "forkserver"):
        self.launch = check_launch(launch)
        if self.launch == "forkserver" and "forkserver" not in multiprocessing.get_all_start_methods():
            logging.getLogger(__name__).warning("no forkserver on this platform: every command starts as a subprocess")
            self.launch = "subprocess"
        self._ctx = None

    def _forkserver(self):
        if self._ctx is None:
            self._ctx = multiprocessing.get_context("forkserver")
            # Not '__main__' (the default): the server must not import the calling script (pytest, a CLI).
            self._ctx.set_forkserver_preload(PRELOAD)
        return self._ctx

    def start(self, cmd: list[str], log: IO, cwd: Path | None = None) -> Started:
        """Start ``cmd`` with its output (stdout and stderr) appended to the open file ``log``."""
        target = _entry_point(cmd[0]) if self.launch == "forkserver" else None
        if target is None:
            return Started(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, cwd=cwd))
        log.flush()
        proc = self._forkserver().Process(
            target=_run_entry_point, args=(target, list(cmd), log.name, None if cwd is None else str(cwd),
                                           dict(os.environ)), daemon=False)
        proc.start()
        return Started(proc)
