"""mss: the evaluator of one MSS lab layout (scene, kinematics, URDF, tension, collision, maps).

Entry points: `load_scene(path)` reads and validates a scene file; `evaluate_scene(scene)` gives
the `FeasibilityMaps` of its workspace grid (`Evaluator` reuses what did not change between
layouts); `build_urdf(scene)` and `joint_configuration(scene, d)` give the reversed-tree URDF and
the joint values that put D at `d`. Everything `layout_opt` uses of mss is exported here, so the
search imports `mss`, not its modules.

The names are imported on first use (PEP 562), so that reading a scene or refusing a bad one
(`mss.scene`, `mss.errors`) does not import the evaluator stack (fcl, trimesh, cvxpy): the command
line starts in a fraction of the time. Three functions share their module's name, and once that
module is imported the package attribute of its name is the module, not the function: they are
exported as `evaluate_scene` (`mss.evaluate.evaluate`), `build_safe_maps`
(`mss.safe_maps.safe_maps`) and `bench_main` (`mss.bench.main`).
"""

import importlib

_HOME = {  # module -> the names it exports under their own name
    "collision": ("collision_parts", "fcl_obstacle"),
    "conditions": ("CONDITIONS", "infeasible_label", "map_sets", "reported", "volume_keys", "volume_labels"),
    "errors": ("InputFileError", "MssError", "SceneError"),
    "evaluate": ("Evaluator", "FeasibilityMaps", "check_points"),
    "exact_map": ("exact_collision_map",),
    "files": ("check_creatable", "partial_path", "process_alive", "remove_dead_partials", "staged_folder", "write_atomic", "write_text_atomic"),
    "geometry": ("transform_points",),
    "grid": ("DEFAULT_MAX_POINTS", "WorkspaceGrid", "check_grid_size"),
    "kinematics": ("ON_PULLEY_TOLERANCE", "cables", "platform_from_coupling"),
    "lab_files": ("lab_urdf", "planning_scene_text"),
    "maps": ("map_mesh", "map_meshes", "write_stl"),
    "path_check": ("check_path",),
    "path_file": ("read_path_csv",),
    "scene": ("LAB_SIZE", "Obstacle", "Scene", "load_scene", "save_scene"),
    "urdf": ("build_urdf", "joint_configuration"),
    "validation": ("FileModel", "Real", "read_yaml_mapping", "validate"),
}
_RENAMED = {  # exported name -> (module, name there): the functions named like their module
    "bench_main": ("bench", "main"),
    "build_safe_maps": ("safe_maps", "safe_maps"),
    "evaluate_scene": ("evaluate", "evaluate"),
}
_WHERE = {name: (module, name) for module, names in _HOME.items() for name in names} | _RENAMED
__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module 'mss' has no attribute '{name}'")
    module, attribute = _WHERE[name]
    return getattr(importlib.import_module(f".{module}", __name__), attribute)
