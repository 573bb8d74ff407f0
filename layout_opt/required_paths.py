"""Required paths: test-campaign trajectories of the manipulator that every solution must keep feasible.

An experiment's `constraints.required_paths` lists CSV files in the `check-path` format (relative
to the experiment file), each for point E (the default, as `check-path --point`) or D. They are
read once, when the experiment is loaded, into `PathRequirement`s of D positions; a layout is then
checked by `mss.path_check.check_path` (every straight move, continuously), after a cheap look at
the rows alone (`mss.evaluate.check_points`: an infeasible row already breaks the path).
"""

from pathlib import Path
from typing import Literal, NamedTuple

import numpy as np

from mss import FileModel, InputFileError, platform_from_coupling, read_path_csv

WORKSPACE_TOLERANCE = 1e-9  # [m] a row this close outside the workspace box still counts as inside


class RequiredPath(FileModel):
    """`{file: paths/a.csv, point: E}`; a bare file name means point E."""

    file: Path
    point: Literal["D", "E"] = "E"


class PathRequirement(NamedTuple):
    """One required path as loaded: its D positions and where each row came from."""

    key: str  # constraints.required_paths[i]
    file: str  # as written in the experiment
    points: np.ndarray  # (N, 3) D positions [m], lab frame
    lines: tuple[int, ...]  # the CSV line of each row


class PathVerdict(NamedTuple):
    """Why a layout breaks a required path: how badly (for the optimiser) and in words (for the journal)."""

    violation: float  # infeasible rows, or 0.5 if only a move between feasible rows fails
    detail: str  # names the path file and the move


def load_required_paths(experiment_path: Path, entries, scene, error: type[InputFileError]) -> tuple[PathRequirement, ...]:
    """Read every required path of an experiment; `error` (file, key, problem, fix) if one is unusable."""
    requirements = []
    low, high = np.asarray(scene.workspace.min) - WORKSPACE_TOLERANCE, np.asarray(scene.workspace.max) + WORKSPACE_TOLERANCE
    for index, entry in enumerate(entries):
        entry = entry if isinstance(entry, RequiredPath) else RequiredPath(file=entry)
        key = f"constraints.required_paths[{index}]"
        file = (Path(experiment_path).parent / entry.file).resolve()
        try:
            path = read_path_csv(file)
        except InputFileError as problem:
            raise error(experiment_path, key, f"{entry.file}: {problem.key + ': ' if problem.key else ''}{problem.problem}", problem.fix) from None
        points = path.points if entry.point == "D" else platform_from_coupling(path.points, scene.mss.coupling_offset)
        outside = np.nonzero(((points < low) | (points > high)).any(axis=1))[0]
        if len(outside):
            k = outside[0]
            raise error(
                experiment_path, key,
                f"{entry.file}: line {path.lines[k]}: D at ({', '.join(f'{v:g}' for v in points[k])}) lies outside the workspace "
                f"box {list(scene.workspace.min)} - {list(scene.workspace.max)}",
                "required paths must lie in the workspace; check the units and --point (E or D)",
            )
        requirements.append(PathRequirement(key, str(entry.file), points, tuple(int(line) for line in path.lines)))
    return tuple(requirements)


def path_verdict(layout, requirement: PathRequirement) -> PathVerdict | None:
    """None if every move of the path is feasible in `layout`, else why not."""
    from mss import check_path, check_points

    rows = check_points(layout, requirement.points).feasible
    moves = len(requirement.points) - 1
    if not rows.all():
        k = int(np.argmin(rows))
        move = max(k, 1)  # row k ends move k (1-based) and starts move k + 1
        detail = f"{requirement.file}: move {move} of {moves}: the row at line {requirement.lines[k]} is not feasible"
        return PathVerdict(float((~rows).sum()), detail)
    result = check_path(layout, requirement.points)
    if result.feasible:
        return None
    first = result.first_problem
    lines = f"lines {requirement.lines[first.move]} -> {requirement.lines[first.move + 1]}"
    return PathVerdict(0.5, f"{requirement.file}: move {first.move + 1} of {moves} ({lines}): {first.detail}")
