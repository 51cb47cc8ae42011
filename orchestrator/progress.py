"""Progress on stderr: a bar on a terminal (appearing once a run has taken more than 2 s), and
without one (a log file, a batch job) a plain line every few seconds. A run's progress starts when
its stepping starts (its first ``fraction``): building, loading and initializing its FMUs print
nothing, so a system that fails there (an algebraic loop, a bad start value) ends in its one error
line, and a slow export prints no "0 %" lines."""

from __future__ import annotations

import sys
import time


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 3600:d}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"


class Lines:
    """``description: 1200/10000 pt (12 %), 85.3 pt/s, 0:00:14 elapsed, 0:01:43 left`` every ``interval`` s."""

    def __init__(self, description: str, total: float, unit: str, stream, interval: float = 5.0):
        self.description, self.total, self.unit, self.stream, self.interval = description, total, unit, stream, interval
        self.n = 0.0
        self.note = ""
        self.start = self.last = time.monotonic()
        self.printed = False

    def update(self, n: float) -> None:
        self.n += n
        now = time.monotonic()
        if now - self.last >= self.interval:
            self.last = now
            self.line(now)

    def line(self, now: float) -> None:
        elapsed = now - self.start
        rate = self.n / elapsed if elapsed > 0 else 0.0
        left = (self.total - self.n) / rate if rate > 0 else float("nan")
        fraction = self.n / self.total if self.total else 1.0
        text = (f"{self.description}: {self.n:g}/{self.total:g} {self.unit} ({100 * fraction:.0f} %), "
                f"{rate:.3g} {self.unit}/s, {_duration(elapsed)} elapsed"
                + (f", {_duration(left)} left" if left == left else "") + (f", {self.note}" if self.note else ""))
        print(text, file=self.stream, flush=True)
        self.printed = True

    def close(self) -> None:
        now = time.monotonic()
        if self.printed or now - self.start >= 2.0:
            self.line(now)


class Bar:
    """``start=False``: nothing is shown, and no time counts, until the first ``fraction`` or
    ``advance`` (a run's stepping starting); a bar that never started prints nothing on close."""

    def __init__(self, description: str, total: float = 100, unit: str = "%", enabled: bool = True,
                 interval: float = 5.0, stream=None, start: bool = True):
        self._bar = self._lines = None
        self._args = (description, total, unit, enabled, interval, stream or sys.stderr)
        self.started = False
        self.total = total
        self.n = 0.0
        if start:
            self.start()

    def start(self):
        """Show the bar from now (once)."""
        if self.started:
            return
        self.started = True
        description, total, unit, enabled, interval, stream = self._args
        if enabled and stream.isatty():
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=description, unit=unit, delay=2.0, file=stream, leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]"
                                        "{postfix}")
        elif enabled:
            self._lines = Lines(description, total, unit, stream, interval)

    def fraction(self, f: float):
        """Callback for cosim.simulation.simulate: the fraction done, 0..1 (0 when stepping starts)."""
        self.start()
        done = round(self.total * min(max(f, 0.0), 1.0))
        if done > self.n:
            self.advance(done - self.n)

    def advance(self, n: float = 1):
        self.start()
        self.n += n
        if self._bar is not None:
            self._bar.update(n)
        elif self._lines is not None:
            self._lines.update(n)

    def note(self, text: str):
        """A short status after the count (``3 failed``)."""
        if self._bar is not None:
            self._bar.set_postfix_str(text, refresh=False)
        elif self._lines is not None:
            self._lines.note = text

    def close(self):
        if self._bar is not None:
            self._bar.close()
        elif self._lines is not None:
            self._lines.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
