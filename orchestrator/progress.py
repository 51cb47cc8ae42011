"""A progress bar on stderr that only appears once a run has taken more than 2 s."""

from __future__ import annotations

import sys


class Bar:
    def __init__(self, description: str, total: float = 100, unit: str = "%", enabled: bool = True):
        self._bar = None
        if enabled:
            from tqdm import tqdm

            self._bar = tqdm(total=total, desc=description, unit=unit, delay=2.0, file=sys.stderr, leave=False,
                             bar_format="{desc}: {percentage:3.0f}%|{bar}| {n_fmt}/{total_fmt} [{elapsed}<{remaining}]")

    def fraction(self, f: float):
        """Callback for cosim.simulation.simulate: the fraction done, 0..1."""
        if self._bar is not None:
            done = round(self._bar.total * min(max(f, 0.0), 1.0))
            if done > self._bar.n:
                self._bar.update(done - self._bar.n)

    def advance(self, n: int = 1):
        if self._bar is not None:
            self._bar.update(n)

    def close(self):
        if self._bar is not None:
            self._bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
