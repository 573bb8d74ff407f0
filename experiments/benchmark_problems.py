"""Layout problems with known optima, for measuring the optimisers (compare_optimisers.py).

Built from the bundled lab (scenes/oos_lab) on a reduced workspace grid, 0.5 x 0.5 x 0.1 m
(12 x 11 x 26 = 3,432 points instead of the paper's 24,633: the same physics, about 7 times
faster per evaluation, so that every method gets five seeds on a shared 2-core machine):

- crate (2 axes): a 1 x 1 x 2.4 m crate moves in x and y, a cabinet holds the corner at the
  origin; 0.3 m clearance. The optimum lies against the clearance to the equipment rack, near
  the corner (4.2, 0.5) of the bounds. Known optimum: an exhaustive grid (`exhaustive`).
- rails (8 axes): the four pulleys slide in x and y (+-0.6 m about the bundled lab's positions;
  the baseline has them 0.4 m inwards in both), no obstacles: force only.
- lab (11 axes): the mockup satellite, the fixture table and a 0.8 x 0.8 x 1.8 m crate move in x, y and yaw, the
  pulleys p1 and p3 slide along rails in x; floor, 0.2 m clearance, a grasp point on the
  satellite kept feasible.

`write(problem, folder)` writes `scene.yaml` and `experiment.yaml` there and returns the
experiment's path.
"""

from pathlib import Path

import yaml

REPO = Path(__file__).resolve().parents[1]
LAB = REPO / "scenes" / "oos_lab" / "scene.yaml"
REDUCED_SPACING = [0.5, 0.5, 0.1]
CRATE = {"name": "crate", "box": [1.0, 1.0, 2.4], "pose": {"xyz": [2.0, 1.0, 1.2], "rpy": [0.0, 0.0, 0.0]}}
SMALL_CRATE = {"name": "crate", "box": [0.8, 0.8, 1.8], "pose": {"xyz": [2.0, 1.0, 0.9], "rpy": [0.0, 0.0, 0.0]}}
CABINET = {"name": "cabinet", "box": [0.5, 0.5, 1.8], "pose": {"xyz": [0.25, 0.25, 0.9], "rpy": [0.0, 0.0, 0.0]}}
GRASP_POINT = {"obstacle": "mockup_satellite", "offset": [-0.8, 0.0, 2.2]}
SATELLITE_RANGE = {"x": [1.5, 4.5], "y": [0.5, 2.5], "yaw": [-0.6, 0.6]}  # its 2 m solar wing points to +y
LAB_FLOOR = {"min": [-0.5, -0.5], "max": [6.0, 5.5]}


def _lab() -> dict:
    scene = yaml.safe_load(LAB.read_text())
    for obstacle in scene["obstacles"]:
        if "mesh" in obstacle:
            obstacle["mesh"] = str(LAB.parent / obstacle["mesh"])
    scene["workspace"]["spacing"] = list(REDUCED_SPACING)
    return scene


def _crate() -> tuple[dict, dict]:
    scene = _lab()
    scene["obstacles"] = [o for o in scene["obstacles"] if o["name"] != "mockup_satellite"] + [CABINET, CRATE]
    experiment = {
        "search": {"obstacles": {"crate": {"x": [0.5, 4.2], "y": [0.5, 4.5]}}},
        "constraints": {"floor": {"min": [0.0, 0.0], "max": [5.5, 5.0]}, "clearance": 0.3},
    }
    return scene, experiment


def _rails() -> tuple[dict, dict]:
    scene = _lab()
    scene["obstacles"] = []
    search = {}
    for pulley in scene["mss"]["pulleys"]:
        x, y, z = pulley["position"]
        search[pulley["name"]] = {"x": [x - 0.6, x + 0.6], "y": [y - 0.6, y + 0.6]}
        pulley["position"] = [x + (0.4 if x < 2.75 else -0.4), y + (0.4 if y < 2.5 else -0.4), z]  # the lab as found: pulleys pulled in
    return scene, {"search": {"pulleys": search}}


def _ten_axes() -> tuple[dict, dict]:
    scene = _lab()
    scene["obstacles"].append(SMALL_CRATE)
    room = {"x": [0.5, 5.0], "y": [0.5, 4.5], "yaw": [-3.1416, 3.1416]}
    experiment = {
        "search": {
            "obstacles": {"mockup_satellite": SATELLITE_RANGE, "fixture_table": dict(room), "crate": dict(room)},
            "pulleys": {"p1": {"x": [-1.0, 0.0]}, "p3": {"x": [5.5, 6.5]}},
        },
        "constraints": {"floor": LAB_FLOOR, "clearance": 0.2, "required_feasible": [GRASP_POINT]},
    }
    return scene, experiment


PROBLEMS = {"crate": _crate, "rails": _rails, "lab": _ten_axes}


def write(problem: str, folder: Path) -> Path:
    """Write the scene and experiment of `problem` into `folder`; return the experiment file."""
    scene, experiment = PROBLEMS[problem]()
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "scene.yaml").write_text(yaml.safe_dump(scene, sort_keys=False))
    experiment = {"scene": "scene.yaml", **experiment, "objective": {"kind": "feasible_volume"}}
    path = folder / "experiment.yaml"
    path.write_text(yaml.safe_dump(experiment, sort_keys=False))
    return path
