"""Wall-clock timing for the benchmark scripts: the fastest of repeated calls on a noisy machine."""

import statistics
import time


def timed(call, repeats: int = 1):
    """(result of the fastest call, smallest wall time [s], median [s]) over `repeats` calls."""
    times, best = [], None
    for _ in range(repeats):
        start = time.perf_counter()
        result = call()
        times.append(time.perf_counter() - start)
        if times[-1] == min(times):
            best = result
    return best, min(times), statistics.median(times)
