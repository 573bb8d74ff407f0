"""The path file of `mss-layout check-path` and of an experiment's required paths: a CSV file with a
header naming x, y, z (and optionally t, increasing), then one position per row [m, s].

Kept apart from `mss.path_check` (FCL, the tension LP) so that a bad file is refused without
importing the evaluator.
"""

import csv
import math
from pathlib import Path
from typing import NamedTuple

import numpy as np

from .errors import InputFileError
from .scene import LAB_SIZE

COLUMNS = ("x", "y", "z")
OPTIONAL_COLUMNS = ("t",)


class PathFileError(InputFileError):
    """A path CSV file is unusable (missing column, bad number, too few rows)."""


class PathInput(NamedTuple):
    points: np.ndarray  # (N, 3) [m] as written (point E or D)
    times: np.ndarray | None  # (N,) [s] or None
    lines: np.ndarray  # (N,) int, the file line of each row (header is line 1)


def read_path_csv(path) -> PathInput:
    """Read a path CSV: a header naming x, y, z (and optionally t), then one position per row.

    Raises `PathFileError` with one line (file, line, column, problem, fix) on any bad input.
    """
    path = Path(path)
    if not path.is_file():
        raise PathFileError(path, "", "is a folder, not a file" if path.is_dir() else "file not found", "check the path")
    try:
        text = path.read_text(encoding="utf-8-sig")
    except OSError as problem:
        raise PathFileError(path, "", f"cannot be read ({problem.strerror})", "check its permissions") from None
    except UnicodeDecodeError:
        raise PathFileError(path, "", "not a UTF-8 text file", "give a CSV file with a header x,y,z") from None
    plain = plain_rows(text)
    read = plain if plain is not None else rows_one_by_one(path, text)
    far = np.argwhere(np.abs(read.points) > LAB_SIZE)
    if len(far):
        row, axis = far[0]
        raise PathFileError(path, f"line {read.lines[row]}, column '{COLUMNS[axis]}'", f"{read.points[row, axis]:g} m is beyond any lab ({LAB_SIZE:g} m)", "write positions in metres")
    return read


def rows_one_by_one(path: Path, text: str) -> PathInput:
    """The file's rows read by `csv`, each field checked, refused at the first bad one."""
    reader = csv.reader(text.splitlines())
    try:
        rows = [(number, row) for number, row in enumerate(reader, start=1) if any(c.strip() for c in row)]
    except csv.Error as problem:
        raise PathFileError(path, f"line {reader.line_num}", f"not a readable CSV row ({problem})", "give one position per row: x,y,z") from None
    if not rows:
        raise PathFileError(path, "", "file is empty", "write a header x,y,z and at least two rows")
    header_line, header = rows[0]
    names = [name.strip().lower() for name in header]
    allowed = COLUMNS + OPTIONAL_COLUMNS
    for name in names:
        if name not in allowed:
            raise PathFileError(path, f"line {header_line} (header)", f"unknown column '{name}'", "columns are x, y, z and optionally t")
        if names.count(name) > 1:
            raise PathFileError(path, f"line {header_line} (header)", f"column '{name}' appears twice", "name each column once")
    for name in COLUMNS:
        if name not in names:
            raise PathFileError(path, f"line {header_line} (header)", f"missing column '{name}'", "the header must name x, y and z")
    data = rows[1:]
    if len(data) < 2:
        raise PathFileError(path, "", f"{len(data)} position row(s); a path needs at least 2", "add rows")
    values = np.empty((len(data), len(names)))
    for k, (number, row) in enumerate(data):
        if len(row) != len(names):
            raise PathFileError(path, f"line {number}", f"{len(row)} fields, the header has {len(names)}", "give one value per column")
        for j, (name, field) in enumerate(zip(names, row)):
            try:
                value = float(field)
            except ValueError:
                raise PathFileError(path, f"line {number}, column '{name}'", f"'{field.strip()}' is not a number", "write a number in metres (t in seconds)") from None
            if not math.isfinite(value):
                raise PathFileError(path, f"line {number}, column '{name}'", f"{field.strip()} is not finite", "write a finite number")
            values[k, j] = value
    points = values[:, [names.index(name) for name in COLUMNS]]
    times = values[:, names.index("t")] if "t" in names else None
    lines = np.array([number for number, _ in data])
    if times is not None:
        backwards = np.nonzero(np.diff(times) <= 0)[0]
        if len(backwards):
            k = backwards[0] + 1
            raise PathFileError(path, f"line {lines[k]}, column 't'", f"t = {times[k]:g} does not increase (previous {times[k - 1]:g})", "times must increase")
    return PathInput(points, times, lines)


def plain_rows(text: str) -> PathInput | None:
    """The `PathInput` of a plain file (no quotes, no blank lines, the columns once each, numbers
    numpy reads, all finite, times increasing, two rows or more) parsed by numpy at once; None for
    any other file, which `rows_one_by_one` reads or refuses with its message."""
    lines = text.splitlines()
    if '"' in text or len(lines) < 3 or any(not line.strip() for line in lines):
        return None
    names = [name.strip().lower() for name in lines[0].split(",")]
    if sorted(names) not in (sorted(COLUMNS), sorted(COLUMNS + OPTIONAL_COLUMNS)):
        return None
    try:
        values = np.loadtxt(lines[1:], delimiter=",", comments=None, ndmin=2, dtype=float)
    except ValueError:
        return None
    if values.shape[1] != len(names) or not np.isfinite(values).all():
        return None
    times = values[:, names.index("t")] if "t" in names else None
    if times is not None and (np.diff(times) <= 0).any():
        return None
    return PathInput(values[:, [names.index(name) for name in COLUMNS]], times, np.arange(2, len(lines) + 1))
