"""mss: the evaluator of one MSS lab layout (scene, kinematics, URDF, tension, collision, maps).

Entry points: `load_scene(path)` reads and validates a scene file; `evaluate(scene)` gives the
`FeasibilityMaps` of its workspace grid; `build_urdf(scene)` and `joint_configuration(scene, d)`
give the reversed-tree URDF and the joint values that put D at `d`.
"""

from .evaluate import Evaluator, FeasibilityMaps, check_points, evaluate
from .scene import Scene, load_scene, save_scene
from .urdf import build_urdf, joint_configuration

__all__ = [
    "Evaluator",
    "FeasibilityMaps",
    "Scene",
    "build_urdf",
    "check_points",
    "evaluate",
    "joint_configuration",
    "load_scene",
    "save_scene",
]
