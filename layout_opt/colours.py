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


def nearest_in_mask(maps, mask: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Flat grid index (V,) of the grid point in `mask` nearest to each vertex of its map mesh."""
    grid = maps.grid
    inside = np.asarray(mask, bool).reshape(grid.shape)
    indices = distance_transform_edt(~inside, sampling=grid.spacing, return_distances=False, return_indices=True)
    ijk = np.rint((np.asarray(vertices) - grid.box_min) / grid.spacing).astype(np.int64)
    ijk = np.clip(ijk, 0, np.array(grid.shape) - 1)
    nearest = indices[:, ijk[:, 0], ijk[:, 1], ijk[:, 2]]
    return np.ravel_multi_index(tuple(nearest), grid.shape)


def collision_colours(maps, vertices: np.ndarray) -> np.ndarray:
    """RGBA (V, 4) of collision-map vertices: the colour of the obstacle blocking the nearest point."""
    mask = ~maps.collision_free
    palette = np.array([obstacle_colour(j) for j in range(max(len(maps.obstacle_names), 1))] + [NO_DISTRIBUTION_COLOUR], np.uint8)
    blocking = maps.collision.blocking_obstacle[nearest_in_mask(maps, mask, vertices)]
    return _with_alpha(palette[np.where(blocking >= 0, blocking, len(palette) - 1)])


def force_colours(maps, vertices: np.ndarray) -> np.ndarray:
    """RGBA (V, 4) of force-map vertices: blue where f_min binds, red where f_max does, grey where
    no distribution exists (at the nearest force-infeasible grid point)."""
    mask = ~maps.force_feasible
    bound = maps.tension.limiting_bound[nearest_in_mask(maps, mask, vertices)]
    palette = np.array([SLACK_COLOUR, OVERLOAD_COLOUR, NO_DISTRIBUTION_COLOUR], np.uint8)
    return _with_alpha(palette[np.where(bound >= 0, bound, 2)])


def _with_alpha(rgb: np.ndarray) -> np.ndarray:
    return np.concatenate([rgb, np.full((len(rgb), 1), MAP_ALPHA, np.uint8)], axis=1)


def map_colours(maps, name: str, vertices: np.ndarray) -> np.ndarray:
    """RGBA (V, 4) of the vertices of condition `name`'s map."""
    colouring = MAP_COLOURINGS.get(name)
    if colouring is None:
        return _with_alpha(np.tile(np.array(PLAIN_MAP_COLOUR, np.uint8), (len(vertices), 1)))
    return colouring(maps, vertices)


MAP_COLOURINGS = {"collision": collision_colours, "force": force_colours}
