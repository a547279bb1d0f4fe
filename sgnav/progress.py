"""Episode progress: a rich bar on a terminal, plain lines otherwise (logs, CI, Hydra launchers)."""

from __future__ import annotations

import sys
import time
from typing import TextIO


class EpisodeProgress:
    """Shows episodes done, SR so far and the ETA."""

    def __init__(self, total: int, done: int, successes: int, label: str, stream: TextIO | None = None) -> None:
        self.total, self.done, self.successes = total, done, successes
        self.label = label
        self.stream = stream or sys.stdout
        self._started = time.monotonic()
        self._new = 0
        self._bar = None
        if self.stream.isatty():
            from rich.console import Console
            from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

            self._bar = Progress(
                TextColumn("[bold]{task.description}"),
                BarColumn(),
                MofNCompleteColumn(),
                TextColumn("SR {task.fields[sr]}"),
                TimeRemainingColumn(),
                console=Console(file=self.stream, force_terminal=True),
            )
            self._task = self._bar.add_task(label, total=total, completed=done, sr=self._sr())
            self._bar.start()

    def _sr(self) -> str:
        return f"{self.successes / self.done:.3f}" if self.done else "-"

    def _eta_seconds(self) -> float | None:
        if not self._new:
            return None
        return (time.monotonic() - self._started) / self._new * (self.total - self.done)

    def episode_done(self, success: bool, episode_id: str) -> None:
        self.done += 1
        self._new += 1
        self.successes += int(bool(success))
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, sr=self._sr())
            return
        eta = self._eta_seconds()
        eta_text = time.strftime("%H:%M:%S", time.gmtime(eta)) if eta is not None else "-"
        print(
            f"[{self.label}] {self.done}/{self.total} episode={episode_id} success={int(bool(success))} "
            f"SR={self._sr()} ETA={eta_text}",
            file=self.stream,
            flush=True,
        )

    def close(self) -> None:
        if self._bar is not None:
            self._bar.stop()
