"""Progress wherever a person waits: a live bar on stderr when it is a terminal, plain
lines when it is not (a log file, a pipe, CI), nothing with ``--quiet``.

A command makes one :class:`Progress` and reports its stages::

    with Progress("map3d", total=3) as progress:
        progress.begin("mapping in texture space")   # a stage starts
        ...
        progress.advance("frame 3")                  # a step of a known count is done

On a terminal the bar shows the current stage, ``k/total`` and the time elapsed. Without
a terminal each :meth:`~Progress.begin` prints one line, ``eri3d map3d: [2/3] rendering
the views (41 s)``, and :meth:`~Progress.advance` one line at most every
``every`` seconds (and always for the last step), so a piped run is never silent for
long nor floods its log.
"""

from __future__ import annotations

import time

from . import commands

__all__ = ["Progress"]


class Progress:
    """Stages and steps of one command (see the module docstring).

    Parameters
    ----------
    command : str
        The command's name, the prefix of the plain lines.
    total : int, optional
        The number of stages and steps (:meth:`begin` and :meth:`advance` calls), when known.
    enabled : bool, optional
        Default: unless ``--quiet``.
    every : float
        Seconds between the plain lines of :meth:`advance`.
    remaining : bool
        Also show the estimated time remaining (for steps of similar length).
    console : rich.console.Console, optional
        Where to draw (default: stderr).
    """

    def __init__(
        self,
        command: str,
        total: int | None = None,
        *,
        enabled=None,
        every: float = 10.0,
        remaining=False,
        console=None,
    ):
        from rich.console import Console

        self.command, self.total, self.every, self.remaining = command, total, every, remaining
        self.enabled = commands.verbosity >= commands.NORMAL if enabled is None else enabled
        self.console = console or Console(stderr=True)
        self.live = self.enabled and self.console.is_terminal
        self.done, self._t0, self._last_line = 0, time.perf_counter(), float("-inf")
        self._bar = self._task = None

    def start(self) -> Progress:
        """Show the bar (on a terminal); :meth:`stop` ends it. ``with Progress(...)`` does both."""
        if self.live and self._bar is None:
            from rich.progress import BarColumn, MofNCompleteColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
            from rich.progress import Progress as Bar

            columns = [TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn()]
            columns += [TimeRemainingColumn()] if self.remaining else []
            self._bar = Bar(*columns, console=self.console, transient=False)
            self._bar.start()
            self._task = self._bar.add_task(self.command, total=self.total)
        return self

    def stop(self, *, finished: bool = True) -> None:
        """End the bar (idempotent); ``finished``: the last stage begun is done too."""
        if self._bar is not None:
            if finished:
                self._bar.update(self._task, completed=self.done)
            self._bar.stop()
            self._bar = None

    def __enter__(self) -> Progress:
        return self.start()

    def __exit__(self, exc_type, exc, tb) -> None:
        self.stop(finished=exc_type is None)

    def _line(self, label: str) -> None:
        count = f"[{self.done}/{self.total}] " if self.total else ""
        seconds = time.perf_counter() - self._t0
        self.console.print(f"eri3d {self.command}: {count}{label} ({seconds:.0f} s)", markup=False, highlight=False)
        self._last_line = time.perf_counter()

    def begin(self, label: str) -> None:
        """Stage ``label`` starts (the previous one is done)."""
        self.done += 1
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done - 1, description=label)
        elif self.enabled and not self.live:
            self._line(label)

    def advance(self, label: str, steps: int = 1) -> None:
        """``steps`` steps are done, the last one ``label``."""
        self.done += steps
        if self._bar is not None:
            self._bar.update(self._task, completed=self.done, description=label)
        elif self.enabled and not self.live:
            last = self.total is not None and self.done >= self.total
            if last or time.perf_counter() - self._last_line >= self.every:
                self._line(label)

    def set(self, done: int, total: int | None = None, label: str | None = None) -> None:
        """Jump to ``done`` of ``total`` (e.g. samples kept from an earlier run)."""
        self.done, self.total = done, total if total is not None else self.total
        if self._bar is not None:
            self._bar.update(self._task, completed=done, total=self.total, description=label or self.command)
