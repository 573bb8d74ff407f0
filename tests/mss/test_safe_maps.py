"""Safe maps on random scenes: every non-feasible D (by the per-point reference) lies inside its
map, and a feasible D inside a map has a non-feasible position within the stated over-reach."""

import numpy as np
import pytest
import trimesh
import yaml

import mss.conditions
import mss.safe_maps
from mss.certified_cells import FREE, FULL, UNSURE, cell_lattice, certified_cells
from mss.conditions import Condition, ForceFeasible, Reachable
from mss.evaluate import check_points
from mss.safe_maps import MAP_KEYS, MeshBound, safe_maps
from mss.scene import load_scene
from mss.voxel_mesh import cells_mesh, fill_non_manifold

CELL = 0.08  # [m] finest cell diagonal: coarse, so the tests stay quick
SAMPLES = 500  # random D positions per scene checked against the reference
SEARCH = 300  # local-search samples around a feasible point inside a map


def random_scene(folder, seed: int):
    """A small lab: 3 to 6 pulleys, a rotated box and a tilted, scaled non-convex mesh (a U-channel
    in millimetres), sometimes an f_z range and a coupling rod. (No torus: the exact collision map
    takes minutes on one, see the README.)"""
    rng = np.random.default_rng(seed)
    meshes = folder / "meshes"
    meshes.mkdir(parents=True, exist_ok=True)
    parts = [trimesh.creation.box([600, 100, 400]).apply_translation(offset) for offset in ([0, -250, 0], [0, 250, 0])]
    parts.append(trimesh.creation.box([600, 600, 100]).apply_translation([0, 0, -250]))
    shape = trimesh.boolean.union(parts, engine="manifold")
    shape.export(meshes / "shape.stl")
    count = int(rng.integers(3, 7))
    angles = np.sort(rng.uniform(0, 2 * np.pi, count)) if count > 3 else np.array([0.3, 2.4, 4.4])
    pulleys = [
        {"name": f"p{i}", "position": [float(1.0 + 2.2 * np.cos(a)), float(1.0 + 2.2 * np.sin(a)), float(rng.uniform(2.8, 3.4))]}
        for i, a in enumerate(angles)
    ]
    low = float(rng.uniform(400, 500))
    mss = {
        "pulleys": pulleys,
        "cable_diameter": 0.02,
        "platform_diameter": 0.05,
        "coupling_offset": 0.3,
        "tension_limits": [50.0, 800.0],
        "suspension_force": [low, low + 150.0] if seed % 3 == 0 else low,
        "cable_length_limits": [0.1, 4.0],
    }
    if seed % 2 == 0:
        mss["coupling_diameter"] = 0.04
    data = {
        "name": f"random-{seed}",
        "mss": mss,
        "workspace": {"min": [0.0, 0.0, 0.5], "max": [2.0, 2.0, 1.8], "spacing": [0.25, 0.25, 0.25]},
        "obstacles": [
            {"name": "crate", "box": [0.5, 0.3, 0.6], "pose": {"xyz": [float(rng.uniform(0.3, 0.7)), 1.5, 0.3], "rpy": [0.0, 0.2, float(rng.uniform(0, 3))]}},
            {"name": "shape", "mesh": "meshes/shape.stl", "scale": 0.001,
             "pose": {"xyz": [1.4, float(rng.uniform(0.5, 0.8)), 0.6], "rpy": [float(rng.uniform(-0.6, 0.6)), float(rng.uniform(-0.6, 0.6)), float(rng.uniform(0, 3))]}},
        ],
    }
    path = folder / "scene.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return load_scene(path)


def reference_sets(scene, points) -> dict:
    """Volume key -> (N,) bool of the non-feasible sets, by the per-point reference."""
    result = check_points(scene, points, "reference")
    return {
        "collision_infeasible": ~result.collision_free,
        "force_infeasible": ~result.force_feasible,
        "infeasible": ~result.feasible,
    }


def fast_sets(scene, points) -> dict:
    result = check_points(scene, points)
    return {"collision_infeasible": ~result.collision_free, "force_infeasible": ~result.force_feasible, "infeasible": ~result.feasible}


@pytest.fixture(scope="module", params=[2, 3, 4])
def case(request, tmp_path_factory):
    scene = random_scene(tmp_path_factory.mktemp(f"safe{request.param}"), request.param)
    return scene, safe_maps(scene, CELL)


def test_maps_are_closed_and_stated(case):
    scene, safe = case
    for stem, mesh in safe.meshes().items():
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, stem
        header = safe.header(stem)
        assert len(header) == 80 and b"over-reach <=" in header and b"frame B" in header
    summary = safe.summary()
    assert set(summary["over_reach_m"]) == set(MAP_KEYS.values())
    assert 0 <= summary["over_reach_m"]["collision_infeasible"] < 0.005  # the exact map's polytope excess
    assert all(0 < reach < float("inf") for key, reach in summary["over_reach_m"].items() if key != "collision_infeasible")


def test_every_non_feasible_position_is_inside(case):
    scene, safe = case
    rng = np.random.default_rng(7)
    low, high = np.asarray(scene.workspace.min), np.asarray(scene.workspace.max)
    points = low + rng.random((SAMPLES, 3)) * (high - low)
    sets = reference_sets(scene, points)
    for stem, key in MAP_KEYS.items():
        outside = ~safe.meshes_d[stem].contains(points)
        assert sets[key].any(), key  # the scenes are built so that every set is hit
        assert not (sets[key] & outside).any(), f"{key}: {int((sets[key] & outside).sum())} non-feasible points outside"
        shifted = safe.meshes()[f"{stem}_E"].contains(points - [0, 0, scene.mss.coupling_offset])
        np.testing.assert_array_equal(shifted, ~outside)


def test_feasible_positions_inside_lie_within_the_over_reach(case):
    scene, safe = case
    rng = np.random.default_rng(11)
    low, high = np.asarray(scene.workspace.min), np.asarray(scene.workspace.max)
    points = low + rng.random((4000, 3)) * (high - low)
    sets = fast_sets(scene, points)
    for stem, key in MAP_KEYS.items():
        reach = safe.over_reach[key]
        inside = safe.meshes_d[stem].contains(points) & ~sets[key]
        for point in points[inside][:15]:
            offsets = rng.normal(size=(SEARCH, 3))
            offsets *= (reach * rng.random(SEARCH) ** (1 / 3) / np.linalg.norm(offsets, axis=1))[:, None]
            assert fast_sets(scene, point + offsets)[key].any(), f"{key}: nothing non-feasible within {reach:.3f} m of {point}"


def test_cells_contain_every_kept_cell_and_no_more_than_the_fill():
    rng = np.random.default_rng(3)
    kept = rng.random((9, 8, 7)) < 0.3
    solid = kept.copy()
    added = fill_non_manifold(solid)
    assert (solid >= kept).all() and solid.sum() == kept.sum() + len(added)
    mesh = cells_mesh(solid, np.zeros(3), np.array([0.1, 0.2, 0.3]))
    assert mesh.is_watertight and mesh.is_winding_consistent
    centres = (np.argwhere(kept) + 0.5) * [0.1, 0.2, 0.3]
    assert mesh.contains(centres).all()
    corners = (np.argwhere(kept)[:, None, :] + 0.02 + 0.96 * np.array([[i, j, k] for i in (0, 1) for j in (0, 1) for k in (0, 1)])) * [0.1, 0.2, 0.3]
    assert mesh.contains(corners.reshape(-1, 3)).all()  # the corners too: not cut like marching cubes
    assert mesh.volume == pytest.approx(solid.sum() * 0.1 * 0.2 * 0.3)  # merged faces, the same solid
    assert len(mesh.faces) < 12 * solid.sum()


def test_subdivision_keeps_what_the_classifier_cannot_rule_out():
    lattice = cell_lattice([0, 0, 0], [1, 1, 1], 0.1)
    centre, radius = np.array([0.5, 0.5, 0.5]), 0.3

    def ball(centres, half, context):
        reach = np.linalg.norm(half)
        distance = np.linalg.norm(centres - centre, axis=1) - radius
        return np.where(distance > reach, FREE, np.where(distance < -reach, FULL, UNSURE)).astype(np.int8), context

    cells = certified_cells(lattice, ball)
    kept, stats = cells.kept, cells.stats
    centres = (np.argwhere(np.ones(kept.shape)) + 0.5) * lattice.finest_size
    inside = np.linalg.norm(centres - centre, axis=1) <= radius
    assert kept.reshape(-1)[inside].all()
    assert stats["full"] > 0 and stats["kept_finest"] > 0


class _Slab(Condition):
    """A stand-in for a new condition, bounded by a mesh (a box of D positions): cheaper here than
    the exact collision map it replaces."""

    name, stage, mask_name = "slab", "slab", "slab_free"
    set_name, map_stem, words, symbol = "slab_infeasible", "slab_map", "slab-infeasible", "W_s"
    failure_words, safe_stage = "inside the slab", "slab_map"
    BOX = ((0.5, 0.5, 0.6), (1.0, 1.2, 0.9))

    def safe_bound(self, scene, lattice):
        return MeshBound(trimesh.creation.box(bounds=self.BOX), 0.0)


def test_the_maps_are_those_of_the_conditions(tmp_path, monkeypatch):
    conditions = (Reachable(), _Slab(), ForceFeasible())
    for module in (mss.conditions, mss.safe_maps):
        monkeypatch.setattr(module, "CONDITIONS", conditions)
    monkeypatch.setattr(mss.safe_maps, "MAP_KEYS", mss.conditions.map_sets())
    scene = random_scene(tmp_path, 3)
    maps = safe_maps(scene, CELL)
    assert list(maps.meshes_d) == ["slab_map", "force_map", "infeasible_map"] and set(maps.stats) == {"reachable", "force"}
    assert list(maps.over_reach) == ["force_infeasible", "slab_infeasible", "infeasible"]
    assert maps.volumes["slab_infeasible"] == pytest.approx(np.prod(np.subtract(*_Slab.BOX[::-1])))
    inside = np.random.default_rng(0).uniform(*_Slab.BOX, size=(200, 3))
    points = np.random.default_rng(1).uniform(scene.workspace.min, scene.workspace.max, size=(SAMPLES, 3))
    force_failing = points[~check_points(scene, points).force_feasible]
    infeasible = maps.meshes_d["infeasible_map"]
    assert infeasible.contains(inside).all() and infeasible.contains(force_failing).all()
    assert maps.volumes["infeasible"] >= max(maps.volumes["slab_infeasible"], maps.volumes["force_infeasible"])
