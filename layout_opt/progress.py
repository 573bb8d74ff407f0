"""Progress of long work, with rate and remaining time, for a terminal and for a log file.

On a terminal a rich bar redraws in place; on anything else (a log file, a pipe) a bar would
show only at the end, so `Counter` prints one plain line at the start, then at most one every
`interval_s` seconds, and one at the end:

    optimise: 12/40 candidates (30%), 2.31 candidates/s, about 12 s left, 5 s elapsed; best 34.512 m^3 (#7)

The rate counts the work done since the counter started (work found done, e.g. in a resumed
run's journal, is passed as `done` and not counted as speed).
"""

import time
from contextlib import contextmanager

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, ProgressColumn, TextColumn, TimeElapsedColumn, TimeRemainingColumn
from rich.text import Text

PLAIN_INTERVAL_S = 5.0


def duration_words(seconds: float) -> str:
    """e.g. "12 s", "3 min 20 s", "1 h 05 min"."""
    seconds = max(0, int(round(seconds)))
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {seconds % 3600 // 60:02d} min"


class _RateColumn(ProgressColumn):
    def __init__(self, unit: str):
        super().__init__()
        self.unit = unit

    def render(self, task) -> Text:
        return Text(f"{task.speed:.2f} {self.unit}/s" if task.speed else f"- {self.unit}/s", style="progress.data.speed")


class Counter:
    """Progress of `total` items of `unit`: use as a context manager, call `update(done, note)`."""

    def __init__(self, console: Console, label: str, total: int, unit: str, done: int = 0, interval_s: float = PLAIN_INTERVAL_S, clock=time.monotonic):
        self.console, self.label, self.total, self.unit = console, label, total, unit
        self.interval_s, self.clock = interval_s, clock
        self.done, self.note = done, ""
        self._start_done, self._start = done, clock()
        self._printed_at, self._printed_done = clock(), None
        self._bars = None
        if console.is_terminal:
            columns = (TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), _RateColumn(unit),
                       TimeElapsedColumn(), TextColumn("elapsed,"), TimeRemainingColumn(), TextColumn("left"))
            self._bars = Progress(*columns, console=console)
            self._task = self._bars.add_task(label, total=total, completed=done)

    def __enter__(self):
        if self._bars is not None:
            self._bars.start()
        else:
            self._print()
        return self

    def __exit__(self, *exc):
        if self._bars is not None:
            self._bars.stop()
        elif self.done != self._printed_done:
            self._print()
        return False

    def update(self, done: int, note: str = "") -> None:
        self.done, self.note = done, note
        if self._bars is not None:
            self._bars.update(self._task, completed=done, description=f"{self.label} {note}".strip())
        elif self.clock() - self._printed_at >= self.interval_s:
            self._print()

    def line(self) -> str:
        """The plain progress line as of now."""
        elapsed = self.clock() - self._start
        rate = (self.done - self._start_done) / elapsed if elapsed > 0 else 0.0
        share = f" ({self.done / self.total:.0%})" if self.total else ""
        if self.done >= self.total:
            left = "done"
        elif rate > 0:
            left = f"about {duration_words((self.total - self.done) / rate)} left"
        else:
            left = "time left unknown"
        text = f"{self.label}: {self.done}/{self.total} {self.unit}{share}, {rate:.2f} {self.unit}/s, {left}, {duration_words(elapsed)} elapsed"
        return f"{text}; {self.note}" if self.note else text

    def _print(self) -> None:
        self.console.print(self.line(), markup=False, highlight=False, soft_wrap=True)
        self._printed_at, self._printed_done = self.clock(), self.done


@contextmanager
def stage_progress(console: Console, enabled: bool = True, unit: str = "points"):
    """Yield a `progress(stage, done, total)` callable with one `Counter` of `unit` per stage (or None)."""
    if not enabled:
        yield None
        return
    counters: dict[str, Counter] = {}

    def progress(stage: str, done: int, total: int) -> None:
        if stage not in counters:
            counters[stage] = Counter(console, stage, total, unit).__enter__()
        counters[stage].update(done)
        if done >= total:
            counters[stage].__exit__(None, None, None)

    try:
        yield progress
    finally:
        for counter in counters.values():
            if counter.done < counter.total:
                counter.__exit__(None, None, None)


def mesh_progress(console: Console):
    """`stage_progress` for the load steps of large mesh files (`mss.meshes.LOAD_STEPS`)."""
    return stage_progress(console, unit="steps")
