"""Wall-clock timing: the stages of one evaluation (`Stopwatch`), and for the benchmark scripts
the fastest of repeated calls on a noisy machine (`timed`)."""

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


class Stopwatch:
    """Seconds per named stage, each lap adding the time since the previous one to its stage."""

    def __init__(self):
        self.timings, self._clock = {}, time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        self.timings[stage] = self.timings.get(stage, 0.0) + now - self._clock
        self._clock = now
