"""mss: the evaluator of one MSS lab layout (scene, kinematics, URDF, tension, collision, maps).

Entry points: `load_scene(path)` reads and validates a scene file; `mss.evaluate.evaluate(scene)`
gives the `FeasibilityMaps` of its workspace grid; `build_urdf(scene)` and
`joint_configuration(scene, d)` give the reversed-tree URDF and the joint values that put D at `d`.

The names below are imported on first use (PEP 562), so that reading a scene or refusing a bad
one (`mss.scene`, `mss.errors`) does not import the evaluator stack (fcl, trimesh, cvxpy): the
command line starts in a fraction of the time. (`mss.evaluate` is the module: its function of
the same name is `mss.evaluate.evaluate`.)
"""

import importlib

_HOME = {  # exported name -> its module
    "Evaluator": "evaluate",
    "FeasibilityMaps": "evaluate",
    "check_points": "evaluate",
    "Scene": "scene",
    "load_scene": "scene",
    "save_scene": "scene",
    "build_urdf": "urdf",
    "joint_configuration": "urdf",
}
__all__ = sorted(_HOME)


def __getattr__(name: str):
    if name not in _HOME:
        raise AttributeError(f"module 'mss' has no attribute '{name}'")
    return getattr(importlib.import_module(f".{_HOME[name]}", __name__), name)
