"""One process per run directory, and no leftovers of a job that never started.

A job holds an exclusive ``flock`` on ``<run_dir>/.sgnav.lock`` while it runs, so the same command started twice
cannot run every episode twice: the second process stops at once, naming the first (the lock file records its
PID, host and start time). The kernel drops the lock when its process ends, however it ends (``kill -9``
included), so a lock file left behind never blocks a later run.

A job that fails before its first episode (a bad episodes file, a dead tracking server, ...) leaves its run
directory as it found it: what it and its launcher wrote there (Hydra's ``.hydra/`` and log file, the run
signature, the lock file) is removed, and the directory too when that leaves it empty.
"""

from __future__ import annotations

import contextlib
import fcntl
import os
import shutil
import socket
import time
from collections.abc import Iterable, Iterator
from pathlib import Path
from typing import TextIO

from sgnav.errors import SgnavError

LOCK_FILE = ".sgnav.lock"


@contextlib.contextmanager
def run_dir_lock(run_dir: Path) -> Iterator[None]:
    """Hold the run directory's lock for the ``with`` block.

    Raises:
        SgnavError: another process holds it (the message names that process), or the directory cannot be
            written.
    """
    path = Path(run_dir) / LOCK_FILE
    while True:
        try:
            handle = open(path, "a+", encoding="utf-8")  # "a+": the holder's record stays readable
        except OSError as exc:
            raise SgnavError(f"cannot write to the run directory {run_dir}: {exc.strerror}") from None
        try:
            fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            handle.seek(0)
            holder = handle.read().strip() or "a process that has not yet said which"
            handle.close()
            raise SgnavError(
                f"the run directory {run_dir} is in use by {holder}; wait for it to end, or run this job in "
                "another directory (e.g. name=<other>)"
            ) from None
        # The holder may have removed the file between our open and our lock (a job that never started
        # cleans up): then we hold a lock nobody else can see, and must take the new file's.
        if _same_file(handle, path):
            break
        handle.close()
    try:
        handle.truncate(0)
        started = time.strftime("%Y-%m-%d %H:%M:%S")
        handle.write(f"sgnav process {os.getpid()} on {socket.gethostname()} (since {started})\n")
        handle.flush()
        yield
    finally:
        fcntl.flock(handle, fcntl.LOCK_UN)
        handle.close()


def discard_unstarted(run_dir: Path, files: Iterable[Path]) -> None:
    """Remove ``files`` (files or folders) and the lock file of a job that never ran an episode, then the run
    directory itself when nothing else is left in it. Call it while holding the lock."""
    for path in [*files, Path(run_dir) / LOCK_FILE]:
        if path.is_dir() and not path.is_symlink():
            shutil.rmtree(path, ignore_errors=True)
        else:
            path.unlink(missing_ok=True)
    with contextlib.suppress(OSError):  # not empty: the directory holds something else of the user's
        Path(run_dir).rmdir()


def _same_file(handle: TextIO, path: Path) -> bool:
    try:
        return os.path.samestat(os.fstat(handle.fileno()), os.stat(path))
    except FileNotFoundError:
        return False
