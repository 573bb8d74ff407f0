"""The trade-off front of a run: feasible volume (larger is better) against relocation effort (smaller is better).

A candidate is on the front if it meets every constraint (status ok) and no other such candidate
has at least its volume for at most its relocation, better in one of the two; of candidates with
equal volume and relocation only the lowest id is kept. `RUN_DIR/pareto.csv` lists the front
sorted by relocation, the baseline (relocation 0) first when it meets the constraints.
"""

import csv
import io
from pathlib import Path

import numpy as np

from mss import write_text_atomic

from .journal import Candidate

PARETO_NAME = "pareto.csv"


def nondominated(volumes, relocations) -> np.ndarray:
    """Indices of the non-dominated points (volume up, relocation down), by relocation, first of equals kept."""
    volumes, relocations = np.asarray(volumes, float), np.asarray(relocations, float)
    order = np.lexsort((np.arange(len(volumes)), -volumes, relocations))  # relocation up, volume down, index up
    kept, best = [], -np.inf
    for index in order:
        if volumes[index] > best:
            kept.append(index)
            best = volumes[index]
    return np.array(kept, int)


def front(candidates: list[Candidate]) -> list[Candidate]:
    """The run's front: admissible candidates that no other admissible candidate dominates, by relocation."""
    admissible = [c for c in candidates if c.status == "ok" and c.relocation_m is not None]
    indices = nondominated([c.volumes["feasible_m3"] for c in admissible], [c.relocation_m for c in admissible])
    return [admissible[i] for i in indices]


def hypervolume(gains, relocations, reference_relocation: float) -> float:
    """Area [m^3 m] dominated by the points (gain up, relocation down) above gain 0 and below `reference_relocation`."""
    gains, relocations = np.asarray(gains, float), np.asarray(relocations, float)
    inside = (gains > 0) & (relocations < reference_relocation)
    gains, relocations = gains[inside], relocations[inside]
    kept = nondominated(gains, relocations)
    edges = np.append(relocations[kept], reference_relocation)
    return float(np.sum(np.diff(edges) * gains[kept]))


def write_pareto_csv(path: Path, candidates: list[Candidate], axis_names: list[str]) -> list[Candidate]:
    """RUN_DIR/pareto.csv: id, feasible_m3, relocation_m, the design values; returns the front."""
    members = front(candidates)
    buffer = io.StringIO()
    writer = csv.writer(buffer, lineterminator="\n")
    writer.writerow(["id", "feasible_m3", "relocation_m", *axis_names])
    for c in members:
        writer.writerow([c.id, repr(c.volumes["feasible_m3"]), repr(c.relocation_m), *(repr(v) for v in c.values)])
    write_text_atomic(path, buffer.getvalue())
    return members


def front_report(candidates: list[Candidate], chosen: Candidate, image: str) -> list[str]:
    """report.md's section on the trade-off: where `chosen` sits on the front, the front as a table, the plot."""
    members = front(candidates)
    baseline = candidates[0].volumes.get("feasible_m3") if candidates and candidates[0].status == "ok" else None
    where = ("on the front" if chosen.id in {c.id for c in members}
             else "not on the front (another admissible layout gives at least its volume for at most its relocation)")
    lines = [
        "## Trade-off: feasible volume against relocation effort", "",
        f"This layout (#{chosen.id}) costs {chosen.relocation_m:.2f} m of relocation and is {where}. "
        f"The run's front, {len(members)} layouts (export any with `mss-layout export RUN_DIR --candidate ID`):", "",
        "| candidate | relocation [m] | feasible [m^3] | gain over the baseline [m^3] |", "| ---: | ---: | ---: | ---: |",
    ]
    for c in members:
        gain = f"{c.volumes['feasible_m3'] - baseline:+.3f}" if baseline is not None else "-"
        mark = " (this layout)" if c.id == chosen.id else (" (baseline)" if c.id == 0 else "")
        lines.append(f"| #{c.id}{mark} | {c.relocation_m:.3f} | {c.volumes['feasible_m3']:.3f} | {gain} |")
    return lines + ["", f"![front]({image})"]
