"""The timing helper of the benchmark scripts (run them as ``python benchmarks/NAME.py``)."""

from __future__ import annotations

import statistics
import time
from collections.abc import Callable, Iterable


def median_ms(
    run: Callable[[object], object], inputs: Iterable[object], warmup: int = 1
) -> tuple[float, float]:
    """Median wall and CPU time of ``run(x)`` over ``inputs``, milliseconds, after ``warmup``
    untimed calls on the first inputs. The CPU time is this process's, all threads together: on
    a shared machine it shows the cost without the waits for a core."""
    inputs = list(inputs)
    for x in inputs[:warmup]:
        run(x)
    wall, cpu = [], []
    for x in inputs:
        start, start_cpu = time.perf_counter(), time.process_time()
        run(x)
        wall.append((time.perf_counter() - start) * 1e3)
        cpu.append((time.process_time() - start_cpu) * 1e3)
    return statistics.median(wall), statistics.median(cpu)
