"""Sweep throughput with 1 and 2 Dask workers: 1,000 points of 1 s of the LEV quarter car.

    python bench/sweep_throughput.py [--points 1000] [--duration 1] [--workers 1 2]

The same measurement as bench/sweep_10000.py (points per second, overhead and client
bookkeeping per point, client memory) on longer points."""

from __future__ import annotations

import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

from sweep_10000 import main  # noqa: E402

if __name__ == "__main__":
    main(points=1000, duration=1.0)
