"""What `evaluate` writes for one layout: summary.json, timing.json, maps.npz and the STL maps.

`summary.json` holds no timings, so the same scene gives the same bytes; timings go to
timing.json. Every file is written atomically.
"""

import hashlib
import io
import json
import time
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path

import numpy as np

from mss import FeasibilityMaps, map_meshes, write_atomic, write_stl, write_text_atomic


def package_version() -> str:
    try:
        return version("mss-layout")
    except PackageNotFoundError:
        return "unknown"


def summary(maps: FeasibilityMaps, scene_name: str, scene_path: Path, method: str, exact_volume: float | None = None, safe=None) -> dict:
    """The evaluate summary (see the README): volumes, counts, grid and what blocks.

    `exact_volume` [m^3], W_c of the exact collision map, adds `exact_volume_m3` after `volume_m3`;
    `safe` (a `mss.safe_maps.SafeMaps`) adds `safe_maps` (their volumes and over-reach).
    """
    grid = maps.grid
    data = {
        "scene": scene_name,
        "scene_sha256": hashlib.sha256(Path(scene_path).read_bytes()).hexdigest(),
        "version": package_version(),
        "method": method,
        "grid": {"shape": list(grid.shape), "count": grid.count, "spacing": [float(s) for s in grid.spacing]},
        "volume_m3": maps.volumes,
    }
    if exact_volume is not None:
        data["exact_volume_m3"] = {"collision_infeasible": float(exact_volume)}
    if safe is not None:
        data["safe_maps"] = safe.summary()
    data["counts"] = maps.counts
    data["blocked_by"] = maps.blocked_by
    return data


def json_bytes(data) -> bytes:
    return (json.dumps(data, indent=2) + "\n").encode("utf-8")


def grid_map_header(stem: str) -> bytes:
    """80-byte STL header of a grid map: what it is, in short."""
    point = "E" if stem.endswith("_E") else "D"
    return f"mss-layout grid map (NOT conservative): non-feasible grid points of {point}; frame B".encode()[:80]


def write_maps(folder: Path, meshes: dict, safe=None) -> None:
    """The STL maps by file stem, each with its header (`safe`: the SafeMaps they come from)."""
    for stem, mesh in meshes.items():
        write_stl(mesh, folder / f"{stem}.stl", header=safe.header(stem) if safe is not None else grid_map_header(stem))


def write_evaluation(
    folder: Path, maps: FeasibilityMaps, summary_data: dict, inflate: float, coupling_offset: float, collision_mesh=None, safe=None
) -> dict:
    """Write the evaluate outputs into `folder` (which exists); return the seconds per stage.

    `safe` (a `mss.safe_maps.SafeMaps`) gives the six STL maps; without it they are the grid's,
    and `collision_mesh` (the exact W_c mesh) replaces the grid's collision_map (and, shifted
    down by the coupling offset, collision_map_E).
    """
    timings = dict(maps.timings)
    start = time.perf_counter()
    if safe is not None:
        meshes = safe.meshes()
        timings.update({f"safe_{stage}": seconds for stage, seconds in safe.timings.items()})
    else:
        meshes = map_meshes(maps, inflate=inflate, coupling_offset=coupling_offset)
    if collision_mesh is not None and safe is None:
        meshes["collision_map"] = collision_mesh
        meshes["collision_map_E"] = collision_mesh.copy().apply_translation([0.0, 0.0, -coupling_offset])
    timings["meshing"] = time.perf_counter() - start
    start = time.perf_counter()
    write_maps(folder, meshes, safe)
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **maps.arrays())
    write_atomic(folder / "maps.npz", buffer.getvalue())
    write_atomic(folder / "summary.json", json_bytes(summary_data))
    timings["writing"] = time.perf_counter() - start
    write_text_atomic(folder / "timing.json", json.dumps({"seconds": timings}, indent=2) + "\n")
    return timings
