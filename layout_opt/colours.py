"""Colours of the review pictures (the rerun recording, the floor plan, the editor): one palette.

RGB 0-255. An obstacle keeps its colour (tab10 by scene index) in every picture; a condition's
map is coloured by what causes it (`mss.conditions.Condition.attribution`): the collision map by
the obstacle that blocks, the force map by the tension bound that binds; a condition without a
colouring of its own here gets one plain colour.
"""

import numpy as np
from scipy.ndimage import distance_transform_edt

# tab10, so the floor plan (matplotlib) and the recording agree on an obstacle's colour
OBSTACLE_COLOURS = (
    (31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
    (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207),
)
CABLE_COLOURS = ((230, 25, 75), (60, 180, 75), (0, 130, 200), (245, 130, 48), (145, 30, 180), (70, 240, 240))
SLACK_COLOUR = (60, 110, 230)  # f_min binds: a cable would go slack
OVERLOAD_COLOUR = (220, 40, 40)  # f_max binds: a cable would be overloaded
NO_DISTRIBUTION_COLOUR = (120, 120, 120)  # no tension distribution at all
FEASIBLE_COLOUR = (40, 170, 80)
MAP_ALPHA = 150
PLAIN_MAP_COLOUR = (150, 90, 200)  # a condition's map without a colouring below
VOLUME_COLOURS = {"feasible_m3": FEASIBLE_COLOUR, "best_m3": (0, 0, 0), "collision_infeasible_m3": (255, 127, 14),
                  "force_infeasible_m3": OVERLOAD_COLOUR}
PLAIN_VOLUME_COLOUR = (127, 127, 127)


def obstacle_colour(index: int) -> tuple[int, int, int]:
    """RGB (0-255) of the obstacle at `index` in scene order."""
    return OBSTACLE_COLOURS[index % len(OBSTACLE_COLOURS)]


def nearest_in_mask(grid, mask: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Flat grid index (V,) of the grid point in `mask` nearest to each vertex of its map mesh."""
    inside = np.asarray(mask, bool).reshape(grid.shape)
    indices = distance_transform_edt(~inside, sampling=grid.spacing, return_distances=False, return_indices=True)
    ijk = np.rint((np.asarray(vertices) - grid.box_min) / grid.spacing).astype(np.int64)
    ijk = np.clip(ijk, 0, np.array(grid.shape) - 1)
    nearest = indices[:, ijk[:, 0], ijk[:, 1], ijk[:, 2]]
    return np.ravel_multi_index(tuple(nearest), grid.shape)


def _palette(view, name: str) -> np.ndarray | None:
    """RGB by cause of condition `name` (the last entry for a point without one), or None.

    Collision: the colour of the obstacle that blocks. Force: blue where f_min binds, red where
    f_max does, grey where no distribution exists."""
    if name == "collision":
        return np.array([obstacle_colour(j) for j in range(max(len(view.obstacle_names), 1))] + [NO_DISTRIBUTION_COLOUR], np.uint8)
    if name == "force":
        return np.array([SLACK_COLOUR, OVERLOAD_COLOUR, NO_DISTRIBUTION_COLOUR], np.uint8)
    return None


def map_colours(view, name: str, vertices: np.ndarray) -> np.ndarray:
    """RGBA (V, 4) of the vertices of condition `name`'s map (a `map_view.MapView`): the colour of
    the cause at the nearest failing grid point."""
    palette, causes = _palette(view, name), view.attribution(name)
    if palette is None or causes is None:
        return _with_alpha(np.tile(np.array(PLAIN_MAP_COLOUR, np.uint8), (len(vertices), 1)))
    cause = causes[nearest_in_mask(view.grid, view.failing(name), vertices)]
    return _with_alpha(palette[np.where(cause >= 0, cause, len(palette) - 1)])


def _with_alpha(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.full((len(rgb), 1), MAP_ALPHA, np.uint8)], axis=1)
